"""What the backend needs to know about one device kind, in one record.

Each kind's module (``pneumatic``, ``knee_exo``, ``cable``) builds its
:class:`DeviceKind`; :mod:`backend.session.kinds` lists them in one table. The
session manager asks the table and never branches on a kind's name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from backend.session.admittance import InnerPdGains

__all__ = ["DeviceKind", "KindContext", "SETTINGS_FIELDS"]

#: The fields of ``SessionCreate`` that carry a kind's settings; a kind takes one.
SETTINGS_FIELDS = ("gains", "assist", "resist")


@dataclass(frozen=True)
class KindContext:
    """What a kind's law builder may use of the backend (nothing else reaches it).

    Attributes
    ----------
    database : backend.database.core.Database
        For the patient's stored calibrations.
    compute : backend.compute.ComputePool or None
        For designs that take scipy time (None: run in the caller).
    inner_pd : InnerPdGains
        The pneumatic rig's inner position loop.
    rig_profile : str
        The pneumatic rig's stability profile (``seed-002``).
    allow_unstable_on_simulators : bool
        An engineer's switch: unstable gains run on a *simulated* rig.
    """

    database: Any
    compute: Any
    inner_pd: InnerPdGains
    rig_profile: str = "seed-002"
    allow_unstable_on_simulators: bool = False


@dataclass(frozen=True)
class DeviceKind:
    """One device kind as the session service sees it.

    Attributes
    ----------
    name : str
        The kind a device announces in its ``info`` (``pneumatic``, ...).
    label : str
        How messages name it ("the pneumatic rig").
    settings_field : str
        Which of :data:`SETTINGS_FIELDS` carries its settings.
    settings_model : type[BaseModel]
        The settings' schema (validated by the API).
    settings_noun : str
        How messages name its settings ("admittance gains").
    default_settings : bool
        Whether a session without settings takes the schema's defaults
        (otherwise it is refused with 422).
    build : callable
        ``build(ctx, spec, *, info, patient_limits, patient_leg) -> (law, settings)``:
        the law the worker runs, every check done before any motion (raises
        ``SessionError``), and the settings kept with the recording.
    stored : callable
        ``stored(settings) -> dict``: what the session's row keeps in ``gains``.
    read_stored : callable
        ``read_stored(column) -> dict``: the row's ``gains`` column back as
        ``SessionRead`` fields (``gains``, ``assist``, ``resist``, ``calibration_id``).
    check_live_gains : callable or None
        ``check_live_gains(ctx, session, gains) -> dict``: a running session's new
        gains checked like those it started with (the law's dict), or None when
        the kind takes no live gain change.
    apply_live_change : callable or None
        ``apply_live_change(current, change) -> settings``: for a kind whose live
        change names only part of its settings (the knee's ``assist_scale`` or
        ``delta``), the full settings after it; None: the change is the new
        settings (the rig's gains).
    """

    name: str
    label: str
    settings_field: str
    settings_model: type[BaseModel]
    settings_noun: str
    default_settings: bool
    build: Callable[..., tuple[Any, dict]]
    stored: Callable[[dict], dict]
    read_stored: Callable[[dict], dict]
    check_live_gains: Callable[..., dict] | None = None
    apply_live_change: Callable[[Any, Any], Any] | None = None

    def __post_init__(self):
        if self.settings_field not in SETTINGS_FIELDS:
            raise ValueError(f"settings_field must be one of {SETTINGS_FIELDS}, not {self.settings_field!r}")
