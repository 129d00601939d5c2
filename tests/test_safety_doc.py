"""docs/SAFETY.md traces each hazard to tests: every test it names must exist."""

from __future__ import annotations

import ast
import re

from tests.conftest import ROOT

NAMED = re.compile(r"`(tests/[\w/]+\.py)::(test_\w+)`")


def test_every_test_named_in_the_safety_file_exists():
    text = (ROOT / "docs" / "SAFETY.md").read_text()
    named = NAMED.findall(text)
    assert len(named) >= 20, "SAFETY.md names too few tests"
    missing = []
    for path, name in named:
        file = ROOT / path
        if not file.exists():
            missing.append(f"{path} (no such file)")
            continue
        functions = {n.name for n in ast.walk(ast.parse(file.read_text())) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
        if name not in functions:
            missing.append(f"{path}::{name}")
    assert not missing, "SAFETY.md names tests that do not exist:\n" + "\n".join(missing)
