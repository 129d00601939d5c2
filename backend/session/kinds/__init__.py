"""The device kinds the backend runs sessions on: one table, one line per kind.

Adding a kind means its own modules (its law in ``backend/session/``, its
:class:`DeviceKind` in this package, its device node in ``hardware/``) and one
line in :data:`KINDS`.
"""

from __future__ import annotations

from backend.session.errors import SessionError
from backend.session.kinds import cable, knee_exo, pneumatic
from backend.session.kinds.base import SETTINGS_FIELDS, DeviceKind, KindContext

__all__ = ["KINDS", "DeviceKind", "KindContext", "SETTINGS_FIELDS", "kind_of", "with_settings"]

KINDS: dict[str, DeviceKind] = {k.name: k for k in (pneumatic.KIND, knee_exo.KIND, cable.KIND)}


def kind_of(info: dict) -> DeviceKind:
    """The kind a device's ``info`` announces.

    Raises
    ------
    SessionError
        422 if the backend has no controller for it.
    """
    kind = KINDS.get(info.get("kind"))
    if kind is None:
        raise SessionError(422, f"no controller for device kind {info.get('kind')!r} yet")
    return kind


def with_settings(kind: DeviceKind, spec):
    """``spec`` with the kind's settings present (its defaults if it has them), and no other kind's.

    Raises
    ------
    SessionError
        422 for another kind's settings, or for none where the kind has no defaults.
    """
    others = [f for f in SETTINGS_FIELDS if f != kind.settings_field and getattr(spec, f) is not None]
    if others:
        raise SessionError(422, f"{kind.label} takes {kind.settings_noun} (not {' or '.join(others)})")
    if getattr(spec, kind.settings_field) is None:
        if not kind.default_settings:
            raise SessionError(422, f"a session on {kind.label} needs {kind.settings_noun}")
        spec = spec.model_copy(update={kind.settings_field: kind.settings_model()})  # the defaults, kept with the session
    return spec
