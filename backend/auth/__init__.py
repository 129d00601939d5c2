"""Login sessions, password hashing, rate limiting and role checks."""
