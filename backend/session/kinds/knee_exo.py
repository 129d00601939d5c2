"""The knee exoskeleton (seed 000): fuzzy OFAC designed at start for the patient."""

from __future__ import annotations

import functools

from backend.compute import ComputeUnavailable
from backend.session.errors import SessionError
from backend.session.kinds.base import DeviceKind, KindContext
from backend.session.knee_law import knee_law_spec
from backend.session.schemas import KneeAssistSettings, SessionCreate

__all__ = ["KIND", "DESIGN_TIMEOUT_S"]

#: How long a session start waits for the knee design in the compute pool (about
#: 0.1 s of work; longer only when a fit holds the pool).
DESIGN_TIMEOUT_S = 30.0


def build(ctx: KindContext, spec: SessionCreate, *, info: dict, patient_limits: dict, patient_leg: dict | None):
    """Fuzzy OFAC (designed now for the patient), passive or resistive; every
    gain checked against eq. 36's bounds by the controller before it runs.

    The design (scipy, about 0.1 s) runs in the compute pool, not in the web
    process's GIL.
    """
    a = spec.assist
    design = functools.partial(knee_law_spec, mode=spec.mode, settings=a, device_info=info, patient_limits=patient_limits)
    try:
        law, design_summary = ctx.compute.call(design, timeout_s=DESIGN_TIMEOUT_S) if ctx.compute is not None else design()
    except ValueError as exc:  # InfeasibleBand, UnsafeGains, a trajectory outside the range
        raise SessionError(422, str(exc)) from None
    except ComputeUnavailable as exc:
        raise SessionError(503, str(exc)) from None
    settings = {"assist": a.model_dump(), "design": design_summary, "limits": {
        "knee_rom_rad": list(law.rom_rad), "max_torque_N_m": law.max_torque_N_m}}
    return law, settings


KIND = DeviceKind(
    name="knee_exo",
    label="the knee exoskeleton",
    settings_field="assist",
    settings_model=KneeAssistSettings,
    settings_noun="assist settings",
    default_settings=True,
    build=build,
    stored=lambda settings: {"assist": settings["assist"], "design": settings["design"]},
    read_stored=lambda column: {"assist": (column or {}).get("assist")},
)
