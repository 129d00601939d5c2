"""Per-sample controller of the knee exoskeleton: active-assisted (fuzzy OFAC), passive, active-resistive.

Pure computation, one :meth:`KneeExoController.step` per device period: it
takes the device's measurement and returns the carriage command ``x_m`` [m]
(or ``None``: the device's safe, zero-force state). No array work per step.

Control law (eq. 34, in the physical coordinates). The design works on the
1-DOF model in the knee angle, where the SEA is ``rho^2 K_s`` and the motor
input ``x_m / rho`` (digest 000.3). Its law ``x_md = alpha x_h + beta x_h_dot``
asks the spring for the torque ``rho^2 K_s ((alpha-1) phi + beta phi_dot)``
beyond the unassisted, non-deflected spring. On the real linkage the lever
arm ``dL_e/dphi`` grows with flexion (from 0.05 m upright to 0.2 m at 80
degrees), so the command keeps that torque at every angle::

    x_m = Delta L_e(phi) + (rho^2 / arm(phi)) ((alpha - 1) phi + beta phi_dot)

which is exactly ``rho (alpha phi + beta phi_dot)`` to first order about
upright. With ``alpha = 1, beta = 0`` the spring never deflects (the paper's
unassisted case).

* **active-assisted**: ``(alpha, beta)`` from the fuzzy schedule at the
  estimated movement frequency (:mod:`backend.assist.frequency`); the
  fallback gains (single-band OFAC, feasible over the whole design range)
  while no estimate is available.
* **active-resistive**: fixed ``alpha <= 1, beta <= 0`` (stiffer, more
  damped knee: the patient works against it), inside the same stability
  bounds (:func:`check_gains`).
* **passive**: trajectory tracking; the SEA supplies the torque the relaxed
  limb needs along ``mean + A sin(w t)`` (the knee's own inverse dynamics)
  plus a PD correction, through ``x_m = Delta L_e + tau / (K_s arm)``.

:func:`check_gains` and :func:`check_schedule_gains` are what the backend
calls before a session starts (the gains from a design are checked again
against eq. 35, not trusted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from backend.assist.admittance import (
    OneDofParams,
    alpha_max,
    assisted_coefficients,
    beta_max,
    phase_lag_ratio,
    pointwise_assistance,
)
from backend.assist.fuzzy import TskSchedule
from backend.assist.frequency import FrequencyEstimator
from hardware.plants.knee_exo import (
    TABLE1,
    KneeExoParams,
    knee_torque_N_m,
    linearise,
    sea_length_change_m,
    sea_lever_arm_m,
)

__all__ = [
    "MODES",
    "UnsafeGains",
    "GainCheck",
    "check_gains",
    "check_schedule_gains",
    "knee_design_params",
    "PassiveTrajectory",
    "KneeExoController",
    "ofac_command_m",
]

MODES = ("active-assisted", "passive", "active-resistive")


class UnsafeGains(ValueError):
    """Gains that break a stability bound (or the mode's own conditions)."""


@dataclass(frozen=True)
class GainCheck:
    """Verdict of :func:`check_gains`.

    ``margins`` are ``M_a/M_h, B_a/B_h, K_a/K_h`` (all must be > 0);
    ``worst_pointwise_assistance`` and ``worst_phase_ratio`` are over the
    checked band (NaN if none was given).
    """

    ok: bool
    reason: str
    alpha: float
    beta: float
    alpha_max: float
    beta_max: float
    margins: tuple[float, float, float]
    worst_pointwise_assistance: float = math.nan
    worst_phase_ratio: float = math.nan

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["margins"] = list(self.margins)
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}

    def raise_if_unsafe(self) -> None:
        if not self.ok:
            raise UnsafeGains(self.reason)


def check_gains(
    params: OneDofParams,
    alpha: float,
    beta: float,
    *,
    mode: str = "active-assisted",
    band_rad_s: tuple[float, float] | None = None,
    delta: float | None = None,
    n: int = 2001,
) -> GainCheck:
    """Check OFAC gains against eq. 36's stability bounds (and, given a band, its other constraints).

    Parameters
    ----------
    params : OneDofParams
    alpha, beta : float
    mode : {"active-assisted", "active-resistive"}
        Resistive gains must also oppose the patient: ``alpha <= 1``, ``beta <= 0``.
    band_rad_s : (float, float), optional
        Assisted mode: also require ``PA >= 0`` there (and the phase bound if ``delta``).
    delta : float, optional
    n : int
        Frequencies checked over the band.

    Returns
    -------
    GainCheck

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> r = check_gains(TABLE2_PARAMS, 1.9995, 0.0011)  # the paper's fast rule as printed
    >>> r.ok, r.reason.split(';')[0]
    (False, 'alpha = 1.9995 breaks the stiffness bound alpha < 1 + K_h/K_s = 1.02871 (K_a = -1849.3 N m/rad < 0: unstable)')
    """
    if mode not in ("active-assisted", "active-resistive"):
        raise ValueError(f"gains are checked for active-assisted or active-resistive, not {mode!r}")
    a_max = alpha_max(params)
    if not (math.isfinite(alpha) and math.isfinite(beta)):
        return GainCheck(False, f"gains must be finite numbers (alpha = {alpha!r}, beta = {beta!r})", alpha, beta, a_max, math.nan, (math.nan,) * 3)
    b_max = float(beta_max(params, alpha))
    m, b, k = (float(v) for v in assisted_coefficients(params, alpha, beta))
    margins = (m / params.M_h_kg_m2, b / max(params.B_h_N_m_s_per_rad, 1e-300), k / params.K_h_N_m_per_rad)
    reasons = []
    if not alpha < a_max:
        reasons.append(
            f"alpha = {alpha:g} breaks the stiffness bound alpha < 1 + K_h/K_s = {a_max:.6g} (K_a = {k:.5g} N m/rad"
            f"{' < 0: unstable' if k < 0 else ' = 0: marginal'})"
        )
    if not beta < b_max:
        which = "damping" if b <= 0 else "inertia"
        reasons.append(
            f"beta = {beta:g} breaks the {which} bound beta < {b_max:.6g} (B_a = {b:.5g} N m s/rad, M_a = {m:.5g} kg m^2)"
        )
    if mode == "active-resistive" and (alpha > 1.0 or beta > 0.0):
        reasons.append(f"resistive gains must have alpha <= 1 and beta <= 0 (got alpha = {alpha:g}, beta = {beta:g})")
    worst_pa = worst_ph = math.nan
    if band_rad_s is not None and not reasons:
        w = np.linspace(band_rad_s[0], band_rad_s[1], n)
        pa = pointwise_assistance(params, w, alpha, beta)
        worst_pa = float(pa.min())
        if mode == "active-assisted" and worst_pa < -1e-9:
            wb = float(w[int(np.argmin(pa))])
            reasons.append(f"the gains resist instead of assisting at {wb:.3g} rad/s (point-wise assistance {worst_pa:.3g} < 0)")
        if delta is not None:
            ph = phase_lag_ratio(params, w, alpha, beta)
            worst_ph = float(ph.max())
            if worst_ph > delta + 1e-9:
                wb = float(w[int(np.argmax(ph))])
                reasons.append(f"the relative phase lag {worst_ph:.3g} at {wb:.3g} rad/s exceeds the comfort bound delta = {delta:g}")
    ok = not reasons
    return GainCheck(ok, "gains inside every bound" if ok else "; ".join(reasons), float(alpha), float(beta), a_max, b_max, margins, worst_pa, worst_ph)


def check_schedule_gains(params: OneDofParams, schedule: TskSchedule, delta: float, w_f_rad_s: float, n: int = 2001) -> GainCheck:
    """Check every rule on its membership support and the blended schedule on ``[0, w_f]``.

    Returns the first failing rule's verdict, or an overall one.
    """
    for i in range(schedule.n_rules):
        lo, hi = schedule.support(i)
        res = check_gains(params, schedule.alpha[i], schedule.beta[i], band_rad_s=(lo, min(hi, w_f_rad_s)), delta=delta)
        if not res.ok:
            return GainCheck(False, f"rule {i + 1} ({lo:.3g}-{hi:.3g} rad/s): {res.reason}", res.alpha, res.beta,
                             res.alpha_max, res.beta_max, res.margins, res.worst_pointwise_assistance, res.worst_phase_ratio)
    w = np.linspace(0.0, w_f_rad_s, n)
    a, b = schedule.evaluate(w)
    pa = pointwise_assistance(params, w, a, b)
    ph = phase_lag_ratio(params, w, a, b)
    m, bb, k = assisted_coefficients(params, a, b)
    ok = bool(pa.min() >= -1e-9 and ph.max() <= delta + 1e-9 and (m > 0).all() and (bb > 0).all() and (k > 0).all())
    reason = "schedule inside every bound on [0, w_f]" if ok else (
        f"blended schedule fails: worst point-wise assistance {pa.min():.3g}, worst phase ratio {ph.max():.3g} (delta {delta:g})"
    )
    i = int(np.argmin(pa))
    return GainCheck(ok, reason, float(a[i]), float(b[i]), alpha_max(params), float(beta_max(params, a[i])),
                     (float(m.min() / params.M_h_kg_m2), float(bb.min() / max(params.B_h_N_m_s_per_rad, 1e-300)), float(k.min() / params.K_h_N_m_per_rad)),
                     float(pa.min()), float(ph.max()))


def knee_design_params(plant: KneeExoParams = TABLE1) -> OneDofParams:
    """The 1-DOF design model of the exoskeleton's knee: eq. 31-32 linearised about upright.

    Examples
    --------
    >>> p = knee_design_params()
    >>> round(p.K_h_N_m_per_rad, 3), round(p.K_s_N_m_per_rad, 2)
    (8.937, 21.5)
    """
    lin = linearise(plant)
    return OneDofParams(lin.gamma_kg_m2, lin.psi_N_m_s_per_rad, lin.lambda_N_m_per_rad, lin.K_s_N_m_per_rad, lin.B_s_N_m_s_per_rad)


def ofac_command_m(phi_rad: float, phi_rate_rad_s: float, alpha: float, beta: float, plant: KneeExoParams = TABLE1, rho_m_per_rad: float | None = None) -> float:
    """Carriage position for OFAC gains at a knee state (the law in this module's docstring).

    Examples
    --------
    >>> ofac_command_m(0.3, 0.0, 1.0, 0.0) == sea_length_change_m(0.3)  # transparent
    True
    """
    rho = linearise(plant).rho_m_per_rad if rho_m_per_rad is None else rho_m_per_rad
    arm = sea_lever_arm_m(phi_rad, plant)
    return sea_length_change_m(phi_rad, plant) + (rho * rho / arm) * ((alpha - 1.0) * phi_rad + beta * phi_rate_rad_s)


@dataclass(frozen=True)
class PassiveTrajectory:
    """Passive-mode reference ``mean + A sin(w t)``, ramped in smoothly over ``ramp_s``."""

    frequency_rad_s: float = 1.0
    amplitude_rad: float = 0.3
    mean_rad: float = 0.35
    ramp_s: float = 2.0

    def at(self, t_s: float) -> tuple[float, float, float]:
        s = min(t_s / self.ramp_s, 1.0) if self.ramp_s > 0 else 1.0
        r = s * s * (3 - 2 * s)
        r_d = 6 * s * (1 - s) / self.ramp_s if s < 1.0 else 0.0
        r_dd = (6 - 12 * s) / self.ramp_s**2 if s < 1.0 else 0.0
        w, a = self.frequency_rad_s, self.amplitude_rad
        th = w * t_s
        y, y_d, y_dd = self.mean_rad + a * math.sin(th), a * w * math.cos(th), -a * w * w * math.sin(th)
        return r * y, r_d * y + r * y_d, r_dd * y + 2 * r_d * y_d + r * y_dd


class KneeExoController:
    """One controller per session; :meth:`step` once per device period.

    Parameters
    ----------
    mode : {"active-assisted", "passive", "active-resistive"}
    design_params : OneDofParams
        The knee's 1-DOF model the gains were designed for (checked against).
    plant : KneeExoParams
        Geometry of the SEA linkage (for ``Delta L_e`` and the lever arm).
    period_s : float
    schedule : TskSchedule, optional
        Active-assisted: the fuzzy OFAC schedule.
    fallback_gains : (float, float)
        Active-assisted: gains while the frequency is unknown (single-band OFAC);
        active-resistive: the fixed gains.
    delta, w_f_rad_s : float
        The design's comfort bound and range (the schedule is checked on them).
    trajectory : PassiveTrajectory
        Passive mode.
    passive_pd : (float, float)
        Passive mode: PD gains [N m/rad, N m s/rad] on the angle error.
    max_torque_N_m : float
        Passive mode: cap on the SEA torque asked for.
    x_m_limits_m : (float, float)
        Commands are clipped to the carriage travel.

    Raises
    ------
    UnsafeGains
        If the schedule or the gains fail :func:`check_gains`.

    Examples
    --------
    >>> p = knee_design_params()
    >>> c = KneeExoController("active-resistive", p, fallback_gains=(0.9, -0.01))
    >>> round(c.step((0.1, 0.0)), 6)
    -0.005286
    """

    def __init__(
        self,
        mode: str,
        design_params: OneDofParams,
        plant: KneeExoParams = TABLE1,
        *,
        period_s: float = 0.001,
        schedule: TskSchedule | None = None,
        fallback_gains: tuple[float, float] = (1.0, 0.0),
        delta: float = 0.3,
        w_f_rad_s: float = 10.0,
        trajectory: PassiveTrajectory | None = None,
        passive_pd: tuple[float, float] = (15.0, 0.5),
        max_torque_N_m: float = 25.0,
        x_m_limits_m: tuple[float, float] = (-0.20, 0.05),
    ):
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; one of {', '.join(MODES)}")
        self.mode = mode
        self.params = design_params
        self.plant = plant
        self.period_s = period_s
        self.rho = linearise(plant).rho_m_per_rad
        self.k_rot = design_params.K_s_N_m_per_rad
        self.x_m_limits_m = x_m_limits_m
        self.schedule = schedule
        self.trajectory = trajectory or PassiveTrajectory()
        self.kp, self.kd = passive_pd
        self.max_torque_N_m = max_torque_N_m
        self.w_f_rad_s = w_f_rad_s
        self.estimator = FrequencyEstimator(period_s)
        if mode == "active-assisted":
            if schedule is None:
                raise ValueError("active-assisted mode needs the fuzzy schedule")
            check_schedule_gains(design_params, schedule, delta, w_f_rad_s).raise_if_unsafe()
            check_gains(design_params, *fallback_gains, band_rad_s=(0.0, w_f_rad_s), delta=delta).raise_if_unsafe()
        elif mode == "active-resistive":
            check_gains(design_params, *fallback_gains, mode="active-resistive").raise_if_unsafe()
        self.fallback_gains = fallback_gains
        self.alpha, self.beta = fallback_gains if mode != "passive" else (1.0, 0.0)
        self.omega_hat_rad_s = math.nan
        self.t_s = 0.0
        self.command_m: float | None = None

    def reset(self) -> None:
        """Back to the start (time, frequency estimate)."""
        self.estimator.reset()
        self.t_s = 0.0
        self.omega_hat_rad_s = math.nan
        self.alpha, self.beta = self.fallback_gains if self.mode != "passive" else (1.0, 0.0)

    def step(self, measurement) -> float | None:
        """The carriage command for this period, or ``None`` (safe state) on an unusable measurement.

        ``measurement`` is the device's tuple: its first two values are the
        knee angle [rad] and angular velocity [rad/s]
        (:class:`hardware.sim.knee_exo.KneeExoMeasurement`).
        """
        if measurement is None:
            self.command_m = None
            return None
        phi, phi_d = float(measurement[0]), float(measurement[1])
        if not (math.isfinite(phi) and math.isfinite(phi_d)):
            self.command_m = None
            return None
        t = self.t_s
        self.t_s = t + self.period_s
        p = self.plant
        if self.mode == "passive":
            ref, ref_d, ref_dd = self.trajectory.at(t)
            tau = knee_torque_N_m(ref, ref_d, ref_dd, None, None, p) + self.kp * (ref - phi) + self.kd * (ref_d - phi_d)
            tau = min(max(tau, -self.max_torque_N_m), self.max_torque_N_m)
            x = sea_length_change_m(phi, p) + tau / (p.K_s_N_per_m * sea_lever_arm_m(phi, p))
        else:
            if self.mode == "active-assisted":
                w = self.estimator.update(phi)
                self.omega_hat_rad_s = w
                if math.isnan(w):
                    self.alpha, self.beta = self.fallback_gains
                else:
                    self.alpha, self.beta = self.schedule.gains(min(w, self.w_f_rad_s))
            # The design's SEA torque k_rot ((alpha-1) phi + beta phi_dot), at this angle's lever arm.
            x = ofac_command_m(phi, phi_d, self.alpha, self.beta, p, self.rho)
        lo, hi = self.x_m_limits_m
        self.command_m = min(max(x, lo), hi)
        return self.command_m
