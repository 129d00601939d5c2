"""Benchmarks: `make bench` runs them; results are printed and kept in bench/results/."""
