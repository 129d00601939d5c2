"""Simulated devices: physics from the seeds behind the same interface as a real driver."""
