"""Physical plant models of the rehab rigs (pure functions, SI units)."""
