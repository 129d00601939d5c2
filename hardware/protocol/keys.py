"""Zenoh key expressions of the rehab console (see DESIGN.md, "Zenoh key space").

Every device node lives under ``rehab/<site>/devices/<device_id>/`` and every
session under ``rehab/<site>/sessions/<session_id>/``.  Functions here only
build strings, so the key space is defined in one place.
"""

from __future__ import annotations

import re

__all__ = [
    "DEFAULT_SITE",
    "device_key",
    "devices_wildcard",
    "parse_device_key",
    "session_key",
    "identification_control_key",
    "validate_name",
]

DEFAULT_SITE = "demo"

# ``samples``: a device's DAQ blocks at its own sampling rate (faster than the
# control period), encoded as EmgFrame (n_channels, n_samples); the channels are
# named in the device info's "samples" entry.
DEVICE_TOPICS = ("alive", "info", "state", "emg", "samples", "command", "estop", "config", "claim")

# Zenoh reserves '*', '$', '?', '#' and '/' in key expressions; ids stay plain.
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def validate_name(name: str) -> str:
    """Return ``name`` if it is a valid site, device or session id, else raise.

    Raises
    ------
    ValueError
        If the name is empty, too long or has characters Zenoh reserves.
    """
    if not _NAME_RE.match(name):
        raise ValueError(f"invalid id {name!r}: use letters, digits, '-', '_', '.' (max 64)")
    return name


def device_key(site: str, device_id: str, topic: str) -> str:
    """Key of one device topic, e.g. ``rehab/demo/devices/rig-1/state``."""
    if topic not in DEVICE_TOPICS:
        raise ValueError(f"unknown device topic {topic!r}")
    return f"rehab/{validate_name(site)}/devices/{validate_name(device_id)}/{topic}"


def devices_wildcard(site: str, topic: str) -> str:
    """Key expression matching ``topic`` of every device of a site."""
    if topic not in DEVICE_TOPICS:
        raise ValueError(f"unknown device topic {topic!r}")
    return f"rehab/{validate_name(site)}/devices/*/{topic}"


def parse_device_key(key: str) -> tuple[str, str, str]:
    """Split a device key into ``(site, device_id, topic)``.

    Raises
    ------
    ValueError
        If ``key`` is not a device key.
    """
    parts = key.split("/")
    if len(parts) != 5 or parts[0] != "rehab" or parts[2] != "devices":
        raise ValueError(f"not a device key: {key!r}")
    return parts[1], parts[3], parts[4]


def session_key(site: str, session_id: str, topic: str = "telemetry") -> str:
    """Key of a session topic, e.g. ``rehab/demo/sessions/<id>/telemetry``."""
    return f"rehab/{validate_name(site)}/sessions/{validate_name(session_id)}/{topic}"


def identification_control_key(site: str, identification_id: int) -> str:
    """Key of a device run's ``control`` queryable, declared by the backend that runs it.

    Under the site's session keys (``identification-<id>`` as the name), so the
    access control that lets a site's backends reach each other's session
    controls covers it. Within one site only: identification ids are those of
    the site's shared database, and another site's may be the same number.

    Examples
    --------
    >>> identification_control_key("demo", 7)
    'rehab/demo/sessions/identification-7/control'
    """
    return session_key(site, f"identification-{int(identification_id)}", "control")


def session_key_any_site(session_id: str, topic: str = "control") -> str:
    """Key expression of a session topic at whichever site runs it (session ids are UUIDs)."""
    return f"rehab/*/sessions/{validate_name(session_id)}/{topic}"
