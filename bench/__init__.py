"""Benchmarks: `make bench` runs them; results are printed and kept in bench/results/."""

from __future__ import annotations

import json
from pathlib import Path


def write_result(result: dict, out: Path) -> None:
    """Print a bench's result as JSON and keep it in ``out`` (its folder made if need be)."""
    text = json.dumps(result, indent=2)
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + "\n")
