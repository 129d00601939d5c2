"""The knee exoskeleton's EMG reference trial (MVC): the passive law holding the knee still.

Not a :class:`~backend.session.kinds.base.DeviceKind` of its own: the trial is
a knee-exoskeleton session (its row, recording and review are the kind's),
started by :meth:`backend.session.service.SessionManager.create_emg_reference`
for :mod:`backend.emg.reference_service`, never by ``POST /api/sessions``.
"""

from __future__ import annotations

import functools
import math

from backend.compute import ComputeUnavailable
from backend.session.errors import SessionError
from backend.session.kinds.base import KindContext
from backend.session.knee_law import knee_law_spec
from backend.session.schemas import KneeAssistSettings, SessionCreate, TrajectorySpec

__all__ = ["KIND", "MODE", "HOLD_MARGIN_DEG", "build"]

#: The device kind the trial runs on.
KIND = "knee_exo"
#: The session's mode (no mode a client may ask for).
MODE = "emg-reference"
#: The hold stays this far below the top of the patient's range on the device [deg].
HOLD_MARGIN_DEG = 5.0
#: How long a start waits for the law's checks in the compute pool [s].
DESIGN_TIMEOUT_S = 30.0


def build(ctx: KindContext, *, patient_id: int, device_id: str, info: dict, patient_limits: dict,
          hold_rad: float) -> tuple[SessionCreate, object, dict]:
    """The trial's session spec, law and settings: a passive swing of zero amplitude about the hold.

    The passive mode's law (trajectory tracking through the SEA, its PD and
    the patient's limits) ramps the knee from where it is to ``hold_rad``
    (narrowed into the patient's range on the device, :data:`HOLD_MARGIN_DEG`
    below its top) over its 2 s and holds it there; the patient's push into
    extension meets the law's stiffness, so the knee gives way somewhat (the
    seed's SEA is compliant by design): a near-isometric contraction.

    Raises
    ------
    SessionError
        422 limits the hold does not fit, 503 no compute.
    """
    knee_lo, knee_hi = (math.radians(v) for v in patient_limits["rom_deg"]["knee"])
    dev_lo, dev_hi = info.get("hard_limits", {}).get("knee_angle_rad", (-math.inf, math.inf))
    top = min(knee_hi, dev_hi) - math.radians(HOLD_MARGIN_DEG)
    hold = max(min(float(hold_rad), top), max(knee_lo, dev_lo), 0.0)
    assist = KneeAssistSettings(frequency_rad_s=0.0, amplitude_rad=0.0, mean_rad=round(hold, 4))
    # Validated fields, built without the Mode check: the trial's mode is no mode a client may ask for.
    spec = SessionCreate.model_construct(
        patient_id=patient_id, device_id=device_id, mode=MODE, gains=None, trajectory=TrajectorySpec(),
        assist=assist, resist=None,
    )
    design = functools.partial(knee_law_spec, mode="passive", settings=assist, device_info=info,
                               patient_limits=patient_limits)
    try:
        law, design_summary = ctx.compute.call(design, timeout_s=DESIGN_TIMEOUT_S) if ctx.compute is not None else design()
    except ValueError as exc:
        raise SessionError(422, str(exc)) from None
    except ComputeUnavailable as exc:
        raise SessionError(503, str(exc)) from None
    settings = {"assist": assist.model_dump(), "design": design_summary,
                "limits": {"knee_rom_rad": list(law.rom_rad), "max_torque_N_m": law.max_torque_N_m}}
    return spec, law, settings
