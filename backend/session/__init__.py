"""Controller sessions: a therapist's run of one device in one mode."""
