"""The knee exoskeleton (seed 000): fuzzy OFAC designed at start for the patient.

Its assistance changes live (``PATCH /api/sessions/{id}/gains`` with
``assist_scale`` and/or ``delta``): checked against eq. 36 per band like the
start's design; a setting outside is refused (422) with the nearest one inside,
as the pneumatic rig's gains are.
"""

from __future__ import annotations

import functools

from backend.compute import ComputeUnavailable
from backend.session.errors import SessionError
from backend.session.kinds.base import DeviceKind, KindContext
from backend.session.knee_law import knee_law_spec
from backend.session.schemas import KneeAssistChange, KneeAssistSettings, SessionCreate

__all__ = ["KIND", "DESIGN_TIMEOUT_S", "AssistRefused", "apply_live_change", "check_live_gains"]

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


class AssistRefused(SessionError):
    """A live assistance setting outside eq. 36 (422); ``nearest`` is the nearest one inside."""

    def __init__(self, message: str, nearest: dict | None):
        super().__init__(422, message)
        self.nearest = nearest


def apply_live_change(current: KneeAssistSettings, change) -> KneeAssistSettings:
    """The session's settings after a live change: what the change leaves out keeps its value.

    Raises
    ------
    SessionError
        422 for a body that is not a knee assistance change (e.g. the rig's gains).
    """
    if not isinstance(change, KneeAssistChange):
        raise SessionError(422, "the knee exoskeleton takes assist_scale and/or delta, not admittance gains")
    return current.model_copy(update=change.model_dump(exclude_none=True))


def check_live_gains(ctx: KindContext, session, settings: KneeAssistSettings) -> dict:
    """New assistance for a running session, checked against eq. 36 per band (in the compute pool).

    Returns
    -------
    dict
        What the law takes (:func:`backend.assist.live.law_gains`), kept as the
        recording's ``gain_change`` event.

    Raises
    ------
    SessionError
        422 outside active-assisted mode; :class:`AssistRefused` outside eq. 36,
        with the nearest setting inside; 503 when the compute pool is busy.
    """
    from backend.assist.live import check_live_assist  # numpy design work: not needed to run a loop

    if session.spec.mode != "active-assisted":
        raise SessionError(422, f"only an active-assisted session's assistance changes live (this one is {session.spec.mode})")
    law = session.runner.spec.law  # the start's spec: the patient's design model and range
    job = functools.partial(check_live_assist, law.design_params, law.w_f_rad_s, delta=settings.delta,
                            assist_scale=settings.assist_scale)
    try:
        verdict = ctx.compute.call(job, timeout_s=DESIGN_TIMEOUT_S) if ctx.compute is not None else job()
    except ComputeUnavailable as exc:
        raise SessionError(503, str(exc)) from None
    if not verdict.ok:
        n = verdict.nearest
        hint = (f" Nearest feasible setting: assistance {n['assist_scale'] * 100:.0f} % at delta = {n['delta']:g}."
                if n else " No setting nearby is feasible.")
        raise AssistRefused(f"{verdict.reason}.{hint}", n)
    return verdict.law_gains


KIND = DeviceKind(
    name="knee_exo",
    label="the knee exoskeleton",
    settings_field="assist",
    settings_model=KneeAssistSettings,
    settings_noun="assist settings",
    default_settings=True,
    build=build,
    # A live change stores only the new settings; the start's design stays in the row.
    stored=lambda settings: {"assist": settings["assist"], **({"design": settings["design"]} if "design" in settings else {})},
    read_stored=lambda column: {"assist": (column or {}).get("assist")},
    check_live_gains=check_live_gains,
    apply_live_change=apply_live_change,
)
