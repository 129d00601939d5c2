"""Argument parsing shared by the analysis commands (``rehab stability``, ``rehab resist`` ...)."""

from __future__ import annotations

import math
from collections.abc import Collection

__all__ = ["CliError", "parse_overrides"]


class CliError(ValueError):
    """Bad input: reported on stderr with exit status 2."""


def parse_overrides(items: list[str] | None, known: Collection[str]) -> dict[str, float]:
    """``--set NAME=VALUE`` options as ``{NAME: float}``.

    Raises
    ------
    CliError
        Not ``NAME=VALUE``, a NAME not in ``known``, or a value that is not a
        finite number.

    Examples
    --------
    >>> parse_overrides(["k=33000", " m = 5"], ("k", "m"))
    {'k': 33000.0, 'm': 5.0}
    >>> parse_overrides(["x=1"], ("k",))
    Traceback (most recent call last):
    ...
    backend.cli_args.CliError: unknown parameter 'x' in --set; known: k
    """
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise CliError(f"--set expects NAME=VALUE, got {item!r}")
        if name not in known:
            raise CliError(f"unknown parameter {name!r} in --set; known: {' '.join(known)}")
        try:
            number = float(value)
        except ValueError:
            raise CliError(f"--set {name}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise CliError(f"--set {name}: value must be finite")
        out[name] = number
    return out
