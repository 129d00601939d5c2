"""The cable robot's per-sample controller: estimation (eqs. 13-18), law (eqs. 21-25), forces (eqs. 26-40).

:class:`CableController` is built from a :class:`ControllerConfig`, which is
validated completely before the first sample (gains, force limits, initial
forces, the cable geometry over the range of motion, the reference inside the
range of motion), so nothing moves with a configuration that cannot work.

``step(measurement)`` takes the robot's :class:`~hardware.sim.cable_robot.CableMeasurement`
(or any sequence of the same 11 floats) and returns the 4 cable forces with
diagnostics. It works on plain floats and preallocated buffers; nothing is
allocated per sample beyond small tuples.

Lag compensation (``ControllerConfig.lag_compensation``, beyond the paper):
eqs. 13-14 give tau_p_hat(k) from the sensors of sample k-1, so the law opposes
the patient's torque of the previous sample, and right after the patient's
torque changes sign it opposes the old sign (the ``late_estimate`` losses of
:mod:`backend.resist.opposition`). ``"none"`` is the paper's law. ``"predict"``
feeds the torque term ``-alpha K_tau tau_p`` of eqs. 21/25 with a one-step
linear extrapolation of the estimate::

    tau_p_law(k) = tau_p_hat(k) + (tau_p_hat(k) - tau_p_hat(k-1))

Why this predictor: tau_p_hat(k) is exact up to the tau_m fit error and refers
to sample k-1, so the missing step is a pure one-sample delay; the patient's
torque is smooth on that scale (eqs. 46-48: each step is 0.9-1.1 times the step
of the smooth tau_r, the rate at most 7.5-14 N m per sample), so the first-order
Taylor step is the least-assumption, causal predictor that is exact on a ramp
and flips the sign one sample earlier at a linear zero crossing. It needs no
model of the patient (tau_r is unknown to the controller) and costs two floats
of state. Only the torque term is extrapolated: tau_hat in the acceleration
prediction of eq. 25 stays the eq. 14 value, because extrapolating it too
strengthens the impedance terms against the torque term near a knee crossing
and costs more samples (seeds 0-2, 20 s: knee 94.35-94.50 % against 96.80-97.05 %
with the torque term alone and 96.10-96.20 % without compensation). The
prediction starts at k = 2, once two estimates exist (tau_p_hat(0) is the
placeholder 0 of eq. 42), and restarts when the tau_m fit changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from backend.resist.estimation import TorqueEstimator
from backend.resist.force_distribution import ForceDistributor, ForceLimits, LimitsError
from backend.resist.impedance import GainError, ImpedanceGains, commanded_torque
from hardware.plants.cable_leg import (
    TABLE2_PATIENT,
    TABLE3_CABLES,
    CableGeometry,
    LegParameters,
    ReferenceMotion,
    _jacobian_into,
    check_cable_geometry,
    leg_terms,
)

__all__ = [
    "ControllerConfig",
    "ControllerOutput",
    "CableController",
    "ConfigError",
    "DEFAULT_RANGE_OF_MOTION_RAD",
    "LAG_COMPENSATIONS",
]

#: How the law treats the one-sample delay of tau_p_hat (eqs. 13-14): the paper's
#: ``"none"``, or ``"predict"`` (one-step linear extrapolation; see the module notes).
LAG_COMPENSATIONS = ("none", "predict")

#: Pain-free range of motion (hip, knee) the therapist sets; defaults cover eq. 43 with margin.
DEFAULT_RANGE_OF_MOTION_RAD = ((math.radians(-100.0), math.radians(15.0)), (math.radians(-5.0), math.radians(130.0)))


class ConfigError(ValueError):
    """A controller configuration that is rejected before any motion."""


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller needs, with the paper's values as defaults.

    Parameters
    ----------
    gains : ImpedanceGains
        Mode and gains (eq. 41 by default).
    limits : ForceLimits
        F_min, F_max, dF_max of Table 4.
    period_s : float
        T of Table 4.
    leg, cables : LegParameters, CableGeometry
        The model (Tables 2 and 3).
    reference : ReferenceMotion
        The pre-designed motion (eq. 43) the passive and assisted modes track.
    range_of_motion_rad : ((lo, hi), (lo, hi))
        Pain-free hip and knee range; the reference must stay inside, and the
        cable geometry must be non-singular over it.
    initial_forces_N : 4 floats
        f(-1) (eq. 42: 0.1 N each).
    innate_fit : object, optional
        The calibrated tau_m model (:class:`~backend.resist.calibration.InnateTorqueFit`).
    min_singular_value_m : float
        Geometry check threshold (see :func:`hardware.plants.cable_leg.check_cable_geometry`).
    lag_compensation : {"none", "predict"}
        ``"none"`` (the paper): the torque term acts on tau_p_hat(k) of eq. 18;
        ``"predict"``: on its one-step linear extrapolation (see the module notes).
    """

    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    limits: ForceLimits = field(default_factory=ForceLimits)
    period_s: float = 0.01
    leg: LegParameters = TABLE2_PATIENT
    cables: CableGeometry = TABLE3_CABLES
    reference: ReferenceMotion = field(default_factory=ReferenceMotion)
    range_of_motion_rad: tuple = DEFAULT_RANGE_OF_MOTION_RAD
    initial_forces_N: tuple = (0.1, 0.1, 0.1, 0.1)
    innate_fit: object = None
    min_singular_value_m: float = 5e-3
    lag_compensation: str = "none"

    def validate(self) -> None:
        """Raise a ``ValueError`` subclass naming what is wrong.

        Raises
        ------
        GainError, LimitsError, GeometryError, ConfigError
        """
        if not isinstance(self.gains, ImpedanceGains):
            raise GainError("gains must be an ImpedanceGains")
        if not isinstance(self.limits, ForceLimits):
            raise LimitsError("limits must be a ForceLimits")
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ConfigError(f"control period T must be positive, got {self.period_s!r}")
        if self.lag_compensation not in LAG_COMPENSATIONS:
            raise ConfigError(f"lag_compensation must be one of {', '.join(LAG_COMPENSATIONS)}, got {self.lag_compensation!r}")
        if len(self.initial_forces_N) != 4:
            raise ConfigError("initial_forces_N must hold 4 forces")
        self.limits.check_forces(self.initial_forces_N)
        try:
            (h_lo, h_hi), (k_lo, k_hi) = self.range_of_motion_rad
        except (TypeError, ValueError):
            raise ConfigError("range_of_motion_rad must be ((hip_lo, hip_hi), (knee_lo, knee_hi))") from None
        if not (h_lo < h_hi and k_lo < k_hi) or not all(math.isfinite(v) for v in (h_lo, h_hi, k_lo, k_hi)):
            raise ConfigError(f"range of motion needs finite lo < hi per joint, got {self.range_of_motion_rad!r}")
        if self.gains.tracks_reference:
            (r1lo, r1hi), (r2lo, r2hi) = self.reference.angle_range_rad()
            eps = 1e-9
            if r1lo < h_lo - eps or r1hi > h_hi + eps or r2lo < k_lo - eps or r2hi > k_hi + eps:
                raise ConfigError(
                    "the reference motion leaves the range of motion: hip "
                    f"{math.degrees(r1lo):.1f}..{math.degrees(r1hi):.1f} deg in "
                    f"{math.degrees(h_lo):.1f}..{math.degrees(h_hi):.1f}, knee "
                    f"{math.degrees(r2lo):.1f}..{math.degrees(r2hi):.1f} deg in {math.degrees(k_lo):.1f}..{math.degrees(k_hi):.1f}"
                )
        poses = [(a, b) for a in np.linspace(h_lo, h_hi, 12) for b in np.linspace(k_lo, k_hi, 12)]
        check_cable_geometry(self.cables, self.leg, poses, self.min_singular_value_m)


class ControllerOutput(NamedTuple):
    """One sample of the controller: the command and what it was based on.

    ``tau_p_hat_Nm`` is eq. 18's estimate (the patient's torque of sample k-1);
    ``tau_p_law_Nm`` is what the torque term of eq. 25 acted on: the same, or its
    one-step prediction with ``lag_compensation="predict"``. ``sign_product`` is
    ``sign(tau_p_hat) * sign(tau_cable)`` of this sample.
    """

    forces_N: tuple
    tau_d_Nm: tuple
    tau_cable_Nm: tuple
    tau_hat_Nm: tuple
    tau_m_hat_Nm: tuple
    tau_p_hat_Nm: tuple
    theta_d_rad: tuple
    sign_product: tuple
    exact: bool
    residual_Nm: float
    in_range: bool  # theta inside the therapist's range of motion (a session may stop when not)
    tau_p_law_Nm: tuple = (0.0, 0.0)


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


class CableController:
    """Estimation + impedance law + exact force distribution, one :meth:`step` per sample.

    Raises
    ------
    GainError, LimitsError, GeometryError, ConfigError
        From :meth:`ControllerConfig.validate`, at construction.

    Examples
    --------
    >>> c = CableController(ControllerConfig())
    >>> out = c.step((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1, 0.1))
    >>> len(out.forces_N), all(0.1 <= f <= 2.1 for f in out.forces_N)
    (4, True)
    """

    def __init__(self, config: ControllerConfig | None = None):
        self.config = config = config or ControllerConfig()
        config.validate()
        self.gains = config.gains
        self.estimator = TorqueEstimator(config.leg, config.innate_fit)
        self.distributor = ForceDistributor()
        self.k = 0
        n = config.gains.N_d + 1
        self._hist = [[0.0, 0.0, 0.0, 0.0] for _ in range(n)]  # ring of (t1, t2, w1, w2)
        self._b = [0.0] * 8
        self._b_prev = [0.0] * 8
        self._f = [float(v) for v in config.initial_forces_N]
        self._lo = [0.0] * 4
        self._hi = [0.0] * 4
        (h_lo, h_hi), (k_lo, k_hi) = config.range_of_motion_rad
        self._rom = (h_lo, h_hi, k_lo, k_hi)
        self._predict = config.lag_compensation == "predict"
        self._tp_prev = None  # tau_p_hat(k-1), once there is a real estimate

    def reset(self) -> None:
        """Back to the state before the first sample."""
        self.__init__(self.config)

    def set_innate_fit(self, fit) -> None:
        """Use a (new) calibrated tau_m model from the next sample on."""
        self.estimator.innate_fit = fit
        self._tp_prev = None  # a difference across two fits would be a step, not a trend

    def step(self, m) -> ControllerOutput:
        """One control sample.

        Parameters
        ----------
        m : CableMeasurement or sequence of 11 floats
            ``t, theta1, theta2, omega1, omega2, tau_net1(k-1), tau_net2(k-1), f1..f4 (applied in k-1)``.

        Raises
        ------
        ValueError
            A measurement that is not 11 finite numbers (the state is left unchanged).
        """
        cfg, g = self.config, self.gains
        leg = cfg.leg
        if len(m) != 11 or not all(math.isfinite(v) for v in m):
            raise ValueError(f"a cable-robot measurement is 11 finite numbers, got {tuple(m)!r}")
        t1, t2, w1, w2 = float(m[1]), float(m[2]), float(m[3]), float(m[4])
        bp, b = self._b_prev, self._b  # B(k-1); scratch for B(k)
        # B(k-1) f(k-1) with the forces the drives report for the previous period.
        bf1 = bp[0] * m[7] + bp[1] * m[8] + bp[2] * m[9] + bp[3] * m[10]
        bf2 = bp[4] * m[7] + bp[5] * m[8] + bp[6] * m[9] + bp[7] * m[10]
        th1, th2, tm1, tm2, tp1, tp2 = self.estimator.update((m[5], m[6]), (t1, t2), (w1, w2), (bf1, bf2))
        lp1, lp2 = tp1, tp2  # the patient torque the law opposes
        if self._predict:
            prev = self._tp_prev
            if prev is not None:
                # tau_p_hat(k) is tau_p(k-1): one Taylor step to sample k (see the module notes).
                lp1, lp2 = tp1 + (tp1 - prev[0]), tp2 + (tp2 - prev[1])
            if self.k >= 1:  # tau_p_hat(0) is eq. 42's placeholder, not an estimate
                self._tp_prev = (tp1, tp2)

        # Desired state.
        k = self.k
        hist = self._hist
        n = len(hist)
        slot = hist[k % n]
        slot[0], slot[1], slot[2], slot[3] = t1, t2, w1, w2
        if g.tracks_reference:
            (d1, d2), (dw1, dw2), (da1, da2) = cfg.reference.at(k * cfg.period_s)
        else:
            nd = g.N_d
            old = hist[(k - nd) % n] if k >= nd else hist[0]
            nxt = hist[(k - nd + 1) % n] if k >= nd - 1 else hist[0]
            d1, d2, dw1, dw2 = old[0], old[1], old[2], old[3]
            # omega_d' by the forward difference of eq. 10 on the delayed state.
            da1 = (nxt[2] - old[2]) / cfg.period_s
            da2 = (nxt[3] - old[3]) / cfg.period_s

        m11, m12, m22, cw1, cw2, g1, g2 = leg_terms(leg, t1, t2, w1, w2)
        bias = (cw1 + leg.C1_Nms_per_rad * w1 + leg.K1_Nm_per_rad * t1 + g1,
                cw2 + leg.C2_Nms_per_rad * w2 + leg.K2_Nm_per_rad * t2 + g2)
        tau_d = commanded_torque(g, (m11, m12, m22), bias, (th1, th2), (lp1, lp2),
                                 (d1 - t1, d2 - t2), (dw1 - w1, dw2 - w2), (da1, da2))

        # Forces: exact distribution inside the bounds of eq. 28.
        _jacobian_into(cfg.cables, leg, t1, t2, b)
        lim = cfg.limits
        f, lo, hi = self._f, self._lo, self._hi
        df = lim.df_max_N
        for i in range(4):
            lo_i = max(lim.f_min_N, f[i] - df)
            hi_i = min(lim.f_max_N, f[i] + df)
            # Rounding of f - df can allow a step of df plus one ulp: stay strictly inside.
            while f[i] - lo_i > df:
                lo_i = math.nextafter(lo_i, math.inf)
            while hi_i - f[i] > df:
                hi_i = math.nextafter(hi_i, -math.inf)
            lo[i], hi[i] = lo_i, max(lo_i, hi_i)
        forces, exact, residual = self.distributor.solve(b, tau_d[0], tau_d[1], lo, hi)
        self._f = forces
        self._b_prev, self._b = b, bp  # B(k) becomes B(k-1) for the next sample
        self.k = k + 1
        c1 = b[0] * forces[0] + b[1] * forces[1] + b[2] * forces[2] + b[3] * forces[3]
        c2 = b[4] * forces[0] + b[5] * forces[1] + b[6] * forces[2] + b[7] * forces[3]
        return ControllerOutput(
            (forces[0], forces[1], forces[2], forces[3]),
            tau_d,
            (c1, c2),
            (th1, th2),
            (tm1, tm2),
            (tp1, tp2),
            (d1, d2),
            (_sign(tp1) * _sign(c1), _sign(tp2) * _sign(c2)),
            exact,
            residual,
            self._rom[0] <= t1 <= self._rom[1] and self._rom[2] <= t2 <= self._rom[3],
            (lp1, lp2),
        )
