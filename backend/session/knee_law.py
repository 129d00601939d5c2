"""The knee exoskeleton's session law (seed 000): fuzzy OFAC, passive, resistive.

Wraps :class:`backend.assist.controller.KneeExoController` for the session
loop: reads the device's state frame (knee angle and rate first), commands the
carriage position ``x_m`` with the gains in use, and ends the session when the
knee leaves the patient's range of motion or the SEA torque exceeds the
patient's joint-torque limit (the device's safe state is its zero-force mode).

An active-assisted session's assistance changes live (:meth:`KneeExoLaw.set_gains`):
the backend checks the new scale or comfort bound against eq. 36
(:func:`backend.assist.live.check_live_assist`) and sends the scaled rules.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from backend.assist.admittance import OneDofParams, alpha_max, beta_max
from backend.assist.controller import KneeExoController, PassiveTrajectory, knee_design_params
from backend.assist.fuzzy import TskSchedule
from backend.session.law import LawFault
from hardware.plants.knee_exo import TABLE1, KneeExoParams
from hardware.protocol.schemas import STATE_SCHEMAS

__all__ = ["KneeExoLawSpec", "KneeExoLaw", "knee_law_spec", "knee_params_from_info", "ROM_MARGIN_RAD"]

#: The knee may overshoot the patient's range of motion by this much before the
#: session faults (sensor noise and the swing's small overshoots; about 3 deg).
ROM_MARGIN_RAD = 0.05

_STATE = STATE_SCHEMAS["knee_exo"]
_I_ANGLE, _I_RATE = _STATE.index("knee_angle_rad"), _STATE.index("knee_velocity_rad_s")
_I_SEA, _I_MUSCLE = _STATE.index("sea_torque_N_m"), _STATE.index("muscle_torque_N_m")
_I_MOTOR = _STATE.index("motor_torque_N_m")


@dataclass(frozen=True)
class KneeExoLawSpec:
    """Everything the knee law needs (picklable).

    Parameters
    ----------
    mode : {"active-assisted", "passive", "active-resistive"}
    design_params : OneDofParams
        The patient's 1-DOF knee model the gains were designed and checked for.
    schedule : TskSchedule or None
        Active-assisted: the fuzzy OFAC schedule of the design.
    fallback_gains : (float, float)
        Active-assisted: single-band OFAC gains while the frequency is unknown;
        active-resistive: the fixed gains.
    delta, w_f_rad_s : float
        The design's comfort bound and frequency range.
    trajectory : PassiveTrajectory
        Passive mode's reference.
    rom_rad : (float, float)
        The patient's knee range of motion.
    max_torque_N_m : float
        The patient's joint-torque limit.
    x_m_limits_m : (float, float)
        The carriage travel.
    """

    mode: str
    design_params: OneDofParams
    schedule: TskSchedule | None
    fallback_gains: tuple[float, float]
    delta: float
    w_f_rad_s: float
    trajectory: PassiveTrajectory
    rom_rad: tuple[float, float]
    max_torque_N_m: float
    x_m_limits_m: tuple[float, float]

    kind = "knee_exo"
    channels = (
        "t_s",
        "knee_angle_rad",
        "knee_reference_rad",
        "knee_velocity_rad_s",
        "muscle_torque_N_m",
        "sea_torque_N_m",
        "motor_torque_N_m",
        "x_m_command_m",
        "alpha",
        "beta_s",
        "omega_hat_rad_s",
    )
    viewer_channels = (
        "t_s",
        "knee_angle_rad",
        "knee_reference_rad",
        "muscle_torque_N_m",
        "sea_torque_N_m",
        "motor_torque_N_m",
        "alpha",
        "beta_s",
        "omega_hat_rad_s",
    )

    def build(self, period_s: float) -> "KneeExoLaw":
        return KneeExoLaw(self, period_s)


class KneeExoLaw:
    """Eq. 34 through the SEA linkage, per state frame of the exoskeleton.

    Raises
    ------
    backend.assist.controller.UnsafeGains
        At construction, if the gains or the schedule break a stability bound.
    """

    def __init__(self, spec: KneeExoLawSpec, period_s: float):
        self.spec = spec
        self.controller = KneeExoController(
            spec.mode,
            spec.design_params,
            period_s=period_s,
            schedule=spec.schedule,
            fallback_gains=spec.fallback_gains,
            delta=spec.delta,
            w_f_rad_s=spec.w_f_rad_s,
            trajectory=spec.trajectory,
            max_torque_N_m=spec.max_torque_N_m,
            x_m_limits_m=spec.x_m_limits_m,
        )
        lo, hi = spec.rom_rad
        self._rom = (lo - ROM_MARGIN_RAD, hi + ROM_MARGIN_RAD)

    def set_gains(self, gains: Mapping) -> None:
        """Take a live assistance change (already checked against eq. 36 by the backend).

        ``gains`` is :func:`backend.assist.live.law_gains`'s dict: the scaled
        rules ``rule_alpha``, ``rule_beta`` (one per band, the bands unchanged)
        and ``fallback_alpha``, ``fallback_beta``. The Routh-Hurwitz bounds
        are checked again here (scalar work only: this runs between two
        periods); a change that breaks them faults the session.

        Raises
        ------
        LawFault
            Not an active-assisted session, or gains that do not fit the schedule
            or break a stability bound.
        """
        c = self.controller
        if c.mode != "active-assisted" or c.schedule is None:
            raise LawFault(f"the knee exoskeleton takes live assistance changes in active-assisted mode, not {c.mode}")
        try:
            rule_alpha = tuple(float(a) for a in gains["rule_alpha"])
            rule_beta = tuple(float(b) for b in gains["rule_beta"])
            fallback = (float(gains["fallback_alpha"]), float(gains["fallback_beta"]))
            old = c.schedule
            schedule = TskSchedule(old.edges_rad_s, old.half_widths_rad_s, rule_alpha, rule_beta)
        except (KeyError, TypeError, ValueError) as exc:
            raise LawFault(f"live assistance change not usable ({type(exc).__name__}: {exc})") from None
        p = c.params
        a_max = alpha_max(p)
        for a, b in (*zip(rule_alpha, rule_beta), fallback):
            if not (math.isfinite(a) and math.isfinite(b) and a < a_max and b < float(beta_max(p, a))):
                raise LawFault(f"live assistance change breaks a stability bound of eq. 36 (alpha = {a:g}, beta = {b:g})")
        # Taken at the next step: the schedule for a known frequency, the fallback until then.
        c.schedule, c.fallback_gains = schedule, fallback

    def control(self, values: tuple[float, ...], t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        phi = values[_I_ANGLE]
        lo, hi = self._rom
        if not lo <= phi <= hi:
            raise LawFault(
                f"knee angle {math.degrees(phi):.0f} deg outside the patient's range "
                f"{math.degrees(self.spec.rom_rad[0]):.0f}..{math.degrees(self.spec.rom_rad[1]):.0f} deg"
            )
        sea = values[_I_SEA]
        if abs(sea) > self.spec.max_torque_N_m:
            raise LawFault(f"SEA torque {sea:.1f} N m beyond the patient's limit {self.spec.max_torque_N_m:.1f} N m")
        c = self.controller
        x_m = c.step(values)
        if x_m is None:
            raise LawFault("knee angle or rate not usable")
        reference = c.trajectory.at(t_s)[0] if c.mode == "passive" else phi
        omega = c.omega_hat_rad_s if math.isfinite(c.omega_hat_rad_s) else 0.0
        row = (
            t_s,
            phi,
            reference,
            values[_I_RATE],
            values[_I_MUSCLE],
            sea,
            values[_I_MOTOR],
            x_m,
            c.alpha,
            c.beta,
            omega,
        )
        return (x_m, c.alpha, c.beta), row


def knee_params_from_info(device_info: dict) -> OneDofParams:
    """The 1-DOF design model of a device's knee (its plant's linearisation; Table 1 if it names none).

    Examples
    --------
    >>> round(knee_params_from_info({}).K_s_N_m_per_rad, 2)
    21.5
    """
    plant_values = (device_info.get("parameters") or {}).get("plant")
    return knee_design_params(KneeExoParams(**plant_values) if plant_values else TABLE1)


def knee_law_spec(*, mode: str, settings, device_info: dict, patient_limits: dict) -> tuple[KneeExoLawSpec, dict]:
    """The knee law for a session: the design (active-assisted) and every check, now.

    Parameters
    ----------
    mode : str
    settings : backend.session.schemas.KneeAssistSettings
    device_info : dict
        The device's ``info`` (its plant parameters and hard limits).
    patient_limits : dict
        The patient's clinical limits (``rom_deg["knee"]``, ``max_joint_torque_Nm``).

    Returns
    -------
    spec : KneeExoLawSpec
    summary : dict
        The design's bands, single-band OFAC gains and assistance ratios (or
        the resistive gains / passive trajectory), for the session's record.

    Raises
    ------
    ValueError
        A band without feasible gains, gains outside the stability bounds, or
        a passive trajectory that leaves the patient's range of motion.
    """
    from backend.assist.design import design  # scipy: the compute worker needs it, the loop's process not
    from backend.assist.feasible_set import scaled_gains, scaled_schedule

    params = knee_params_from_info(device_info)
    hard = device_info.get("hard_limits", {})
    knee_lo, knee_hi = (math.radians(v) for v in patient_limits["rom_deg"]["knee"])
    dev_lo, dev_hi = hard.get("knee_angle_rad", (-math.inf, math.inf))
    rom = (max(knee_lo, dev_lo), min(knee_hi, dev_hi))
    if rom[0] >= rom[1]:
        raise ValueError("the patient's knee range of motion does not overlap the device's")
    trajectory = PassiveTrajectory(settings.frequency_rad_s, settings.amplitude_rad, settings.mean_rad)
    schedule = None
    fallback = (1.0, 0.0)
    if mode == "active-assisted":
        result = design(params, settings.w_f_rad_s, settings.delta)
        # The designed assistance scaled about the unassisted point (1: as designed);
        # the controller below checks the scaled rules like any others.
        scale = settings.assist_scale
        schedule = scaled_schedule(result.schedule, scale)
        fallback = scaled_gains(result.ofac.alpha, result.ofac.beta, scale)
        full = result.as_dict()
        summary = {k: full[k] for k in ("bands", "ofac", "assistance_ratio", "worst_pointwise_assistance", "worst_phase_ratio",
                                        "membership", "params", "delta", "w_f_rad_s")}
    elif mode == "active-resistive":
        fallback = (settings.alpha, settings.beta_s)
        summary = {"resistive": {"alpha": settings.alpha, "beta": settings.beta_s}}
    else:
        lo, hi = settings.mean_rad - settings.amplitude_rad, settings.mean_rad + settings.amplitude_rad
        if lo < rom[0] or hi > rom[1]:
            raise ValueError(
                f"passive trajectory {math.degrees(lo):.0f}..{math.degrees(hi):.0f} deg leaves the patient's knee range "
                f"{math.degrees(rom[0]):.0f}..{math.degrees(rom[1]):.0f} deg"
            )
        summary = {"passive": {"frequency_rad_s": settings.frequency_rad_s, "amplitude_rad": settings.amplitude_rad,
                               "mean_rad": settings.mean_rad}}
    spec = KneeExoLawSpec(
        mode=mode,
        design_params=params,
        schedule=schedule,
        fallback_gains=fallback,
        delta=settings.delta,
        w_f_rad_s=settings.w_f_rad_s,
        trajectory=trajectory,
        rom_rad=rom,
        max_torque_N_m=float(patient_limits["max_joint_torque_Nm"]),
        x_m_limits_m=tuple(hard.get("x_m_m", (-0.20, 0.05))),
    )
    spec.build(float(device_info.get("period_s", 0.002)))  # the controller's own checks, before any motion
    return spec, summary
