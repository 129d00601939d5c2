"""Fuzzy output-feedback assistance for the SEA knee exoskeleton (seed 000)."""
