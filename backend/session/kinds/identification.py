"""The pneumatic rig's identification session (seed 003): one configuration's random force, checked.

Not a :class:`~backend.session.kinds.base.DeviceKind` of its own: the session is
a pneumatic-rig session (mode ``identification``, its row, recording and
review are the kind's), started by
:meth:`backend.session.service.SessionManager.create_identification` for
:mod:`backend.identification.device_run`, never by ``POST /api/sessions``.

:func:`plan` does every check that needs no device answer, so a device run
refuses bad input before anything moves: the device's set-up, the force
loop's stability on the patient's leg in each configuration
(:mod:`backend.identification.force_loop`), and an excitation the patient's
force limit would clip or their stroke range would not hold.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from backend.identification.force_loop import DEFAULT_FORCE_GAIN, ForceLoop, check_force_gain
from backend.identification.protocol import ProtocolError, design_excitation
from backend.identification.records import SAFE_DISPLACEMENT_LIMIT_M, Configuration
from backend.identification.subject import Subject
from backend.session.errors import SessionError
from backend.session.identification_law import IdentificationForceSpec
from hardware.plants.leg3dof import LegParameters

__all__ = ["KIND", "MODE", "AMPLITUDE_M", "IdentificationPlan", "force_loop_of_device", "plan", "check_device"]

#: The device kind the identification runs on.
KIND = "pneumatic"
#: The session's mode (no mode a client may ask for).
MODE = "identification"
#: Peak foot displacement the excitation aims at: seed 003's 1 cm, its linearity bound (eq. 19).
AMPLITUDE_M = 0.01
#: The lowest frequency an excitation holds: what a record of T s can resolve (1/T), at least this.
MIN_FREQUENCY_HZ = 0.05


@dataclass(frozen=True)
class IdentificationPlan:
    """One configuration's checked excitation: the force per control period and what was checked."""

    configuration: Configuration
    force_N: tuple[float, ...]
    design: dict
    force_loop: dict
    limits: dict
    geometry: dict

    def settings(self, *, seed: int, duration_s: float) -> dict:
        """What the session's recording and row keep."""
        return {
            "identification": {"configuration": self.configuration.to_dict(), "duration_s": duration_s, "seed": seed,
                               "design": self.design, "force_loop": self.force_loop},
            "limits": self.limits,
            "gains": {"identification": {"force_gain_kp": self.force_loop["kp"]}},
        }


def check_device(info: dict) -> None:
    """Refuse a device that cannot be set up for identification (409)."""
    if info.get("kind") != KIND:
        raise SessionError(409, f"this is a {info.get('kind')!r} device, not a pneumatic rig: the identification runs on the rig")
    if "identification" not in (info.get("config") or {}).get("setup", []):
        raise SessionError(409, "this pneumatic rig offers no identification set-up (no force-control mode)")


def force_loop_of_device(info: dict, kp: float) -> ForceLoop:
    """The rig's force loop from its info (the valves' lag, the air stiffness, the period) with gain ``kp``."""
    params = info.get("parameters") or {}
    try:
        return ForceLoop(kp=float(kp), tau_a_s=float(params["tau_a_s"]),
                         air_stiffness_N_per_m=float(params["nominal_stiffness_N_per_m"]), period_s=float(info["period_s"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise SessionError(422, f"the rig's info does not describe its force loop ({exc})") from None


def plan(*, info: dict, patient_limits: dict, subject: Subject, configuration: Configuration, estimate: LegParameters,
         rel_std=None, duration_s: float, seed: int, force_gain: float = DEFAULT_FORCE_GAIN,
         max_spectral_radius: float = 0.98) -> IdentificationPlan:
    """Check and design one configuration's excitation (pure computation; scipy: run it in the compute pool).

    Parameters
    ----------
    info : dict
        The rig's info (kind, period, parameters, hard limits).
    patient_limits : dict
        ``stroke_m`` and ``max_interaction_force_N`` of the patient on this device.
    subject : Subject
        The patient's leg geometry and masses.
    configuration : Configuration
    estimate : LegParameters
        The leg the design and the force loop's check use: the last fit, or Table 3's.
    rel_std : sequence of float, optional
        The last fit's relative standard errors (weights of the design).
    duration_s : float
        The excitation's length.
    seed : int
        The excitation's random seed.
    force_gain : float
        The device force loop's gain kp.

    Raises
    ------
    SessionError
        409 not a rig with an identification set-up; 422 an unstable force
        gain (with the nearest stable one), an excitation the patient's force
        limit would clip, a safe band the patient's stroke does not hold.
    """
    check_device(info)
    loop = force_loop_of_device(info, force_gain)
    verdict = check_force_gain(loop, subject.geometry, estimate, configuration.angles_rad,
                               max_spectral_radius=max_spectral_radius)
    if not verdict.ok:
        hint = (f" Nearest stable gain: kp = {verdict.nearest_stable_kp:g}." if verdict.nearest_stable_kp is not None
                else " No gain is stable here.")
        raise SessionError(422, f"configuration {configuration.label}: {verdict.reason}.{hint}")
    lo, hi = (float(v) for v in patient_limits["stroke_m"])
    if not (lo <= -SAFE_DISPLACEMENT_LIMIT_M and SAFE_DISPLACEMENT_LIMIT_M <= hi):
        raise SessionError(422, f"the patient's stroke range [{lo:g}, {hi:g}] m does not hold the excitation's safe band "
                                f"of +-{SAFE_DISPLACEMENT_LIMIT_M * 1e3:.0f} mm")
    device_force_N = float((info.get("hard_limits") or {}).get("force_N", [-1100.0, 1100.0])[1])
    max_force_N = min(float(patient_limits["max_interaction_force_N"]), device_force_N)
    period_s = float(info["period_s"])
    try:
        design = design_excitation(
            estimate, subject, configuration, rel_std=rel_std, amplitude_m=AMPLITUDE_M,
            limit_m=SAFE_DISPLACEMENT_LIMIT_M, max_force_N=device_force_N, duration_s=duration_s,
            sample_rate_hz=1.0 / period_s, seed=seed,
            # the commands come once a period: a quarter of their rate keeps the band well inside Nyquist
            frequency_range_hz=(max(MIN_FREQUENCY_HZ, 1.0 / duration_s), 0.25 / period_s),
        )
    except ProtocolError as exc:
        raise SessionError(422, f"configuration {configuration.label}: {exc}") from None
    if design.peak_force_N > max_force_N:
        raise SessionError(422, f"configuration {configuration.label}: the excitation needs {design.peak_force_N:.0f} N "
                                f"for its {AMPLITUDE_M * 1e3:.0f} mm; the patient's force limit of {max_force_N:.0f} N "
                                f"would clip it (raise the limit, or identify on a leg that needs less)")
    force = tuple(float(v) for v in np.round(design.force_N, 4))
    if not all(math.isfinite(v) for v in force):
        raise SessionError(422, f"configuration {configuration.label}: the designed excitation is not finite")
    return IdentificationPlan(
        configuration=configuration, force_N=force, design=design.to_dict(),
        force_loop={**verdict.to_dict(), "tau_a_s": loop.tau_a_s, "air_stiffness_N_per_m": loop.air_stiffness_N_per_m,
                    "period_s": loop.period_s},
        limits={"max_force_N": max_force_N, "safe_band_m": SAFE_DISPLACEMENT_LIMIT_M, "stroke_m": [lo, hi]},
        geometry=asdict(subject.geometry),
    )


def law_of(p: IdentificationPlan) -> IdentificationForceSpec:
    """The session's law: the plan's force, guarded by its safe band and force limit."""
    return IdentificationForceSpec(force_N=p.force_N, limit_m=p.limits["safe_band_m"], max_force_N=p.limits["max_force_N"])
