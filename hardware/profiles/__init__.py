"""Rig profiles: calibrated parameter sets shipped as JSON next to this file.

Each profile ``<name>.json`` holds SI values with units in the key names (see
``seed-002.json``) and, where the values were calibrated, a ``calibration``
record naming the script that produced them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

__all__ = ["PROFILE_DIR", "available_rig_profiles", "load_rig_profile"]

#: Directory holding the profile files (this package).
PROFILE_DIR = Path(__file__).resolve().parent

# Names are plain identifiers so that a name can never escape PROFILE_DIR.
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def available_rig_profiles() -> list[str]:
    """Names of the shipped profiles, sorted.

    Examples
    --------
    >>> "seed-002" in available_rig_profiles()
    True
    """
    return sorted(p.stem for p in PROFILE_DIR.glob("*.json"))


def load_rig_profile(name: str) -> dict[str, Any]:
    """Load a rig profile by name.

    Parameters
    ----------
    name : str
        Profile name without extension, e.g. ``"seed-002"``.

    Returns
    -------
    dict
        The parsed JSON object.

    Raises
    ------
    ValueError
        If the name is not a plain profile name.
    FileNotFoundError
        If no such profile exists.

    Examples
    --------
    >>> load_rig_profile("seed-002")["period_s"]
    0.016
    """
    if not _NAME_RE.match(name) or ".." in name:
        raise ValueError(f"invalid profile name {name!r}")
    path = PROFILE_DIR / f"{name}.json"
    if not path.is_file():
        raise FileNotFoundError(f"no rig profile {name!r} (have: {', '.join(available_rig_profiles())})")
    with path.open(encoding="utf-8") as fh:
        profile = json.load(fh)
    if not isinstance(profile, dict):
        raise ValueError(f"profile {name!r} is not a JSON object")
    return profile
