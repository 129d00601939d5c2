"""Simulator of the 4-cable leg-rehabilitation robot of seed 001 (device kind ``cable``).

Physics:

* The 2-DOF sagittal leg of eq. 1 (Table 2 patient, :mod:`hardware.plants.cable_leg`)
  integrated with classical Runge-Kutta at ``substeps`` per control period,
  cable forces and patient torque held over the period (zero-order hold). The
  paper itself steps eq. 10 (forward Euler at T); ``substeps=1,
  integrator="euler"`` reproduces that.
* 4 cables with the Jacobian B of eq. 9 (Table 3 anchors), recomputed at every
  integration stage. The drives clamp a command to ``[0, max_cable_force_N]``
  (a cable cannot push); the controller's own limits are tighter.
* Innate joint torques tau_m with the structure of eq. 19
  (:class:`~hardware.plants.cable_leg.InnateTorqueModel`), multiplied by
  ``1 + eps_j`` with eps_j uniform in +-``innate_tolerance`` and redrawn every
  period: the paper's "5 % tolerance" of the true innate torque about its model.
  ``parameter_tolerance`` optionally perturbs the Table-2 parameters of the
  simulated leg (uniform, fixed per simulator) so that the controller's model
  is wrong too.
* Joint torque sensors measure tau_net of eq. 12 at the start of each period,
  with the forces and patient torque of that period; the value is delivered by
  the next :meth:`CableRobotSimulator.measure`, i.e. one step late (eq. 13).
* The patient is relaxed (tau_p = 0) or produces torque as eqs. 46-49: each
  period a random fraction in [0.9, 1.1] of the reference torque's increment,
  rate-limited at 1400 (hip) and 750 (knee) N m/s, and kept within
  [0.9, 1.1] x the reference torque. The reference torque is, by default, the
  torque that moves the relaxed leg along the reference motion of eq. 43
  (inverse dynamics minus tau_m); the paper records it from a passive-mode
  run, which :class:`PatientEffort` accepts as an array. It can ease in
  (``ease_in_s``: its torque rising from 0), as the device node's patient does
  (:data:`hardware.node.plant.CABLE_EFFORT_EASE_IN_S`).

Safe state (``apply(None)``): every drive ramps its tension towards
``safe_tension_N`` by at most ``safe_ramp_N_per_period``, so the cables stay
taut and no force jumps.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np

from hardware.plants.cable_leg import (
    TABLE2_PATIENT,
    TABLE3_CABLES,
    CableGeometry,
    InnateTorqueModel,
    LegParameters,
    ReferenceMotion,
    _jacobian_into,
    _phi,
    leg_terms,
)

__all__ = [
    "CableRobotConfig",
    "CableMeasurement",
    "PatientEffortModel",
    "PatientEffort",
    "CableRobotSimulator",
    "reference_torque_Nm",
]

# Parameters perturbed by parameter_tolerance (lengths are measured well; the rest is estimated).
_UNCERTAIN = ("m1_kg", "m2_kg", "R1", "R2", "c1", "c2", "K1_Nm_per_rad", "K2_Nm_per_rad", "C1_Nms_per_rad", "C2_Nms_per_rad")


@dataclass(frozen=True)
class CableRobotConfig:
    """Parameters of the simulated cable robot and patient.

    ``innate_tolerance`` is the paper's 5 %. ``parameter_tolerance`` (default 0,
    the paper's setting) perturbs the simulated leg away from Table 2.
    """

    leg: LegParameters = TABLE2_PATIENT
    cables: CableGeometry = TABLE3_CABLES
    innate: InnateTorqueModel = field(default_factory=InnateTorqueModel)
    period_s: float = 0.01
    substeps: int = 5
    integrator: str = "rk4"
    innate_tolerance: float = 0.05
    parameter_tolerance: float = 0.0
    torque_noise_Nm: float = 0.0
    initial_theta_rad: tuple[float, float] = (0.0, 0.0)
    initial_omega_rad_per_s: tuple[float, float] = (0.0, 0.0)
    initial_forces_N: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.1)
    max_cable_force_N: float = 200.0
    safe_tension_N: float = 0.1
    safe_ramp_N_per_period: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        scalars = (self.period_s, self.innate_tolerance, self.parameter_tolerance, self.torque_noise_Nm,
                   self.max_cable_force_N, self.safe_tension_N, self.safe_ramp_N_per_period)
        if not all(math.isfinite(v) for v in scalars):
            raise ValueError("cable robot parameters must be finite")
        if self.period_s <= 0:
            raise ValueError(f"period_s must be positive, got {self.period_s!r}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {self.substeps!r}")
        if self.integrator not in ("rk4", "euler"):
            raise ValueError(f"integrator must be 'rk4' or 'euler', got {self.integrator!r}")
        if not 0 <= self.innate_tolerance < 1 or not 0 <= self.parameter_tolerance < 1:
            raise ValueError("tolerances must be in [0, 1)")
        if self.torque_noise_Nm < 0 or self.max_cable_force_N <= 0 or self.safe_ramp_N_per_period <= 0:
            raise ValueError("noise must be >= 0, max cable force and safe ramp > 0")
        if not 0 <= self.safe_tension_N <= self.max_cable_force_N:
            raise ValueError("safe_tension_N must lie in [0, max_cable_force_N]")
        if len(self.initial_forces_N) != 4 or any(not 0 <= f <= self.max_cable_force_N for f in self.initial_forces_N):
            raise ValueError("initial_forces_N must be 4 values in [0, max_cable_force_N]")


class CableMeasurement(NamedTuple):
    """What the robot's sensors report at one sample (a tuple of floats).

    ``tau_net_*`` is the torque sensors' value from the previous period (eq. 13);
    ``f*_N`` are the forces the drives applied during the previous period.
    """

    t_s: float
    theta_hip_rad: float
    theta_knee_rad: float
    omega_hip_rad_per_s: float
    omega_knee_rad_per_s: float
    tau_net_hip_Nm: float
    tau_net_knee_Nm: float
    f1_N: float
    f2_N: float
    f3_N: float
    f4_N: float


@dataclass(frozen=True)
class PatientEffortModel:
    """Constants of the patient-torque generator, eqs. 46-47 (defaults)."""

    fraction_min: float = 0.9
    fraction_max: float = 1.1
    rate_max_Nm_per_s: tuple[float, float] = (1400.0, 750.0)

    def __post_init__(self) -> None:
        if not 0 <= self.fraction_min <= self.fraction_max:
            raise ValueError("need 0 <= fraction_min <= fraction_max")
        if len(self.rate_max_Nm_per_s) != 2 or any(not (r > 0 and math.isfinite(r)) for r in self.rate_max_Nm_per_s):
            raise ValueError("rate_max_Nm_per_s must be two positive finite rates")


def reference_torque_Nm(
    n_steps: int,
    period_s: float,
    leg: LegParameters = TABLE2_PATIENT,
    innate: InnateTorqueModel | None = None,
    motion: ReferenceMotion | None = None,
) -> np.ndarray:
    """Torque that moves the relaxed leg along the reference motion, sampled at k T.

    ``tau_r = M omega_dot_r + C omega_r + K theta_r + g - tau_m`` (eq. 1 solved
    for the body-plus-cable torque), the continuous-time counterpart of the
    paper's tau_r (eq. 45), shape (n_steps, 2).
    """
    innate = innate or InnateTorqueModel()
    motion = motion or ReferenceMotion()
    out = np.empty((n_steps, 2))
    for k in range(n_steps):
        (t1, t2), (w1, w2), (a1, a2) = motion.at(k * period_s)
        m11, m12, m22, cw1, cw2, g1, g2 = leg_terms(leg, t1, t2, w1, w2)
        p1, p2 = _phi(innate, t1, t2, w1, w2)
        out[k, 0] = m11 * a1 + m12 * a2 + cw1 + leg.C1_Nms_per_rad * w1 + leg.K1_Nm_per_rad * t1 + g1 - p1
        out[k, 1] = m12 * a1 + m22 * a2 + cw2 + leg.C2_Nms_per_rad * w2 + leg.K2_Nm_per_rad * t2 + g2 - p2
    return out


class PatientEffort:
    """The patient's torque tau_p(k) of eqs. 46-49, one value per control period.

    Parameters
    ----------
    reference_torque_Nm : array_like, shape (n, 2)
        tau_r(k) of eq. 45 at the control samples; beyond its end it repeats
        its last ``periodic_steps`` samples (one period of the motion).
    period_s : float
        Control period T.
    rng : numpy.random.Generator
        Source of R (a fresh draw per period and joint).
    model : PatientEffortModel
    periodic_steps : int, optional
        Length of the repeating tail (default: all samples).
    ease_in_steps : int, optional
        Periods over which the torque handed out rises linearly from 0 to eqs. 46-49's
        (default 0: none, the paper's patient, who starts at rest where tau_r(0) holds
        the leg). Eqs. 46-49 themselves run on unscaled.

    Examples
    --------
    >>> p = PatientEffort(np.array([[1.0, -1.0], [2.0, -2.0]]), 0.01, np.random.default_rng(0))
    >>> a = p.next(); 0.9 <= a[0] <= 1.1 and -1.1 <= a[1] <= -0.9
    True
    """

    def __init__(self, reference_torque_Nm, period_s: float, rng: np.random.Generator,
                 model: PatientEffortModel | None = None, periodic_steps: int | None = None, ease_in_steps: int = 0):
        ref = np.asarray(reference_torque_Nm, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != 2 or ref.shape[0] < 1 or not np.all(np.isfinite(ref)):
            raise ValueError("reference_torque_Nm must be a finite (n, 2) array with n >= 1")
        self.reference = ref
        self.periodic_steps = int(periodic_steps or ref.shape[0])
        if not 1 <= self.periodic_steps <= ref.shape[0]:
            raise ValueError("periodic_steps must be in [1, len(reference)]")
        self.period_s = period_s
        self.model = model or PatientEffortModel()
        self.rng = rng
        if int(ease_in_steps) != ease_in_steps or ease_in_steps < 0:
            raise ValueError("ease_in_steps must be a whole number >= 0")
        self.ease_in_steps = int(ease_in_steps)
        self.k = 0
        self.tau = [0.0, 0.0]  # eq. 42: tau = 0 before the start
        self.tau_r_prev = [0.0, 0.0]

    def reference_at(self, k: int) -> tuple[float, float]:
        """tau_r(k), repeating the periodic tail beyond the recorded samples."""
        n = self.reference.shape[0]
        if k >= n:
            p = self.periodic_steps
            k = n - p + (k - n) % p
        return float(self.reference[k, 0]), float(self.reference[k, 1])

    def next(self) -> tuple[float, float]:
        """Advance one period: tau(k) from eqs. 46, 48, 49."""
        m = self.model
        r = self.reference_at(self.k)
        out = [0.0, 0.0]
        for j in range(2):
            frac = (m.fraction_max - m.fraction_min) * float(self.rng.random()) + m.fraction_min  # eq. 48
            tau_p = self.tau[j] + frac * (r[j] - self.tau_r_prev[j])
            step = self.period_s * m.rate_max_Nm_per_s[j]
            tau_pp = min(max(self.tau[j] - step, tau_p), self.tau[j] + step)  # eq. 46
            if r[j] > 0:  # eq. 49
                out[j] = min(max(m.fraction_min * r[j], tau_pp), m.fraction_max * r[j])
            elif r[j] < 0:
                out[j] = min(max(m.fraction_max * r[j], tau_pp), m.fraction_min * r[j])
            else:
                out[j] = 0.0
        self.tau = out
        self.tau_r_prev = [r[0], r[1]]
        self.k += 1
        share = min(1.0, self.k / self.ease_in_steps) if self.ease_in_steps else 1.0
        return share * out[0], share * out[1]


class CableRobotSimulator:
    """The cable robot and the patient's leg behind the device-node plant interface.

    ``measure()`` reads the sensors, ``apply(forces_N)`` commands the 4 cable
    tensions for the next period (``None``: safe state), ``advance(duration_s)``
    integrates the physics.

    Examples
    --------
    >>> sim = CableRobotSimulator(CableRobotConfig(seed=1))
    >>> sim.apply((5.0, 5.0, 5.0, 5.0)); sim.advance(0.01)
    >>> m = sim.measure(); len(m), round(m.t_s, 3)
    (11, 0.01)
    """

    def __init__(self, config: CableRobotConfig | None = None, patient: PatientEffort | None = None):
        self.config = c = config or CableRobotConfig()
        self._rng = np.random.default_rng(c.seed)
        if c.parameter_tolerance > 0:
            factors = {k: 1.0 + c.parameter_tolerance * (2.0 * float(self._rng.random()) - 1.0) for k in _UNCERTAIN}
            self.leg = c.leg.scaled(factors)
        else:
            self.leg = c.leg
        self.h_s = c.period_s / c.substeps
        self.t_s = 0.0
        self.k = 0
        self._sub = 0
        self.theta = [float(v) for v in c.initial_theta_rad]
        self.omega = [float(v) for v in c.initial_omega_rad_per_s]
        self.forces_N = [float(v) for v in c.initial_forces_N]
        self.safe_state = False
        self.patient = patient
        self.tau_p = [0.0, 0.0]
        self._eps = [0.0, 0.0]
        self._tau_net_sample = [0.0, 0.0]  # delivered by the next measure()
        self._tau_net_out = [0.0, 0.0]
        self._forces_out = list(self.forces_N)
        self._b = [0.0] * 8
        self.clamped_commands = 0
        # Truth at the last period start (for tests and plots; a real robot has none).
        self.truth = {"tau_p": (0.0, 0.0), "tau_m": (0.0, 0.0), "tau_cable": (0.0, 0.0)}

    def info(self) -> dict:
        """Parameters and hard limits, JSON-ready (for a device node's ``info``)."""
        c = self.config
        return {
            "kind": "cable",
            "simulated": True,
            "period_s": c.period_s,
            "substeps": c.substeps,
            "integrator": c.integrator,
            "leg": asdict(self.leg),
            "cables": {"anchors_m": [list(p) for p in c.cables.anchors_m], "d": list(c.cables.d), "w_m": list(c.cables.w_m)},
            "innate_tolerance": c.innate_tolerance,
            "parameter_tolerance": c.parameter_tolerance,
            "hard_limits": {"force_N": [0.0, c.max_cable_force_N]},
            "safe_state": {"tension_N": c.safe_tension_N, "ramp_N_per_period": c.safe_ramp_N_per_period},
            "measurement_fields": list(CableMeasurement._fields),
        }

    # -- patient ------------------------------------------------------------------------
    def relax_patient(self) -> None:
        """The patient stops producing torque (tau_p = 0), e.g. for calibration."""
        self.patient = None

    def start_patient_effort(self, reference_torque_Nm=None, model: PatientEffortModel | None = None,
                             motion: ReferenceMotion | None = None, ease_in_s: float = 0.0) -> PatientEffort:
        """The patient starts moving along the reference motion (eqs. 46-49) from now.

        ``reference_torque_Nm`` defaults to one period of :func:`reference_torque_Nm`
        for this leg (the true one), repeated. ``ease_in_s`` (default 0, the paper's
        patient) lets the torque rise from 0 over that time (:class:`PatientEffort`).
        """
        c = self.config
        if reference_torque_Nm is None:
            motion = motion or ReferenceMotion()
            n = max(1, round(motion.period_s / c.period_s))
            reference_torque_Nm = reference_torque_Nm_for(self.leg, c, motion, n)
        self.patient = PatientEffort(reference_torque_Nm, c.period_s, self._rng, model,
                                     ease_in_steps=round(ease_in_s / c.period_s))
        return self.patient

    # -- plant interface ----------------------------------------------------------------
    def apply(self, forces_N) -> None:
        """Command the 4 cable tensions (N) for the next period, or ``None`` for the safe state.

        Raises
        ------
        ValueError
            Not 4 finite values.
        """
        c = self.config
        if forces_N is None:
            self.safe_state = True
            r = c.safe_ramp_N_per_period
            self.forces_N = [min(max(c.safe_tension_N, f - r), f + r) for f in self.forces_N]
            return
        values = [float(v) for v in forces_N]
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"a cable command is 4 finite tensions in N, got {forces_N!r}")
        clamped = [min(max(0.0, v), c.max_cable_force_N) for v in values]
        if clamped != values:
            self.clamped_commands += 1
        self.safe_state = False
        self.forces_N = clamped

    def advance(self, duration_s: float) -> None:
        """Integrate ``duration_s`` of physical time (rounded to whole integration steps)."""
        n = max(0, round(duration_s / self.h_s))
        for _ in range(n):
            if self._sub == 0:
                self._period_start()
            if self.config.integrator == "rk4":
                self._rk4(self.h_s)
            else:
                self._euler(self.h_s)
            self._sub = (self._sub + 1) % self.config.substeps
            if self._sub == 0:
                self.k += 1
                self.t_s = self.k * self.config.period_s
                # The sample taken at the start of the period is now delivered.
                self._tau_net_out = list(self._tau_net_sample)
                self._forces_out = list(self.forces_N)
            else:
                self.t_s += self.h_s

    def measure(self) -> CableMeasurement:
        """Joint angles and velocities now, tau_net of the previous period, forces applied."""
        t, w, tn, f = self.theta, self.omega, self._tau_net_out, self._forces_out
        return CableMeasurement(self.t_s, t[0], t[1], w[0], w[1], tn[0], tn[1], f[0], f[1], f[2], f[3])

    # -- physics --------------------------------------------------------------------------
    def _period_start(self) -> None:
        c = self.config
        if self.patient is not None:
            self.tau_p = list(self.patient.next())
        else:
            self.tau_p = [0.0, 0.0]
        tol = c.innate_tolerance
        self._eps = [tol * (2.0 * float(self._rng.random()) - 1.0) for _ in range(2)] if tol > 0 else [0.0, 0.0]
        t1, t2 = self.theta
        w1, w2 = self.omega
        leg = self.leg
        _, _, _, _, _, g1, g2 = leg_terms(leg, t1, t2, w1, w2)
        _jacobian_into(c.cables, leg, t1, t2, self._b)
        b, f = self._b, self.forces_N
        bf1 = b[0] * f[0] + b[1] * f[1] + b[2] * f[2] + b[3] * f[3]
        bf2 = b[4] * f[0] + b[5] * f[1] + b[6] * f[2] + b[7] * f[3]
        p1, p2 = _phi(c.innate, t1, t2, w1, w2)
        tm1, tm2 = (1.0 + self._eps[0]) * p1, (1.0 + self._eps[1]) * p2
        # eq. 12: what the joint torque sensors see.
        n1 = -leg.C1_Nms_per_rad * w1 - leg.K1_Nm_per_rad * t1 - g1 + bf1 + self.tau_p[0] + tm1
        n2 = -leg.C2_Nms_per_rad * w2 - leg.K2_Nm_per_rad * t2 - g2 + bf2 + self.tau_p[1] + tm2
        if c.torque_noise_Nm > 0:
            n1 += c.torque_noise_Nm * float(self._rng.standard_normal())
            n2 += c.torque_noise_Nm * float(self._rng.standard_normal())
        self._tau_net_sample = [n1, n2]
        self.truth = {"tau_p": (self.tau_p[0], self.tau_p[1]), "tau_m": (tm1, tm2), "tau_cable": (bf1, bf2)}

    def _accel(self, t1: float, t2: float, w1: float, w2: float) -> tuple[float, float]:
        c, leg, b, f = self.config, self.leg, self._b, self.forces_N
        m11, m12, m22, cw1, cw2, g1, g2 = leg_terms(leg, t1, t2, w1, w2)
        _jacobian_into(c.cables, leg, t1, t2, b)
        p1, p2 = _phi(c.innate, t1, t2, w1, w2)
        r1 = (b[0] * f[0] + b[1] * f[1] + b[2] * f[2] + b[3] * f[3] + self.tau_p[0] + (1.0 + self._eps[0]) * p1
              - cw1 - leg.C1_Nms_per_rad * w1 - leg.K1_Nm_per_rad * t1 - g1)
        r2 = (b[4] * f[0] + b[5] * f[1] + b[6] * f[2] + b[7] * f[3] + self.tau_p[1] + (1.0 + self._eps[1]) * p2
              - cw2 - leg.C2_Nms_per_rad * w2 - leg.K2_Nm_per_rad * t2 - g2)
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def _euler(self, h: float) -> None:
        (t1, t2), (w1, w2) = self.theta, self.omega
        a1, a2 = self._accel(t1, t2, w1, w2)
        self.theta = [t1 + h * w1, t2 + h * w2]  # eq. 10
        self.omega = [w1 + h * a1, w2 + h * a2]

    def _rk4(self, h: float) -> None:
        (t1, t2), (w1, w2) = self.theta, self.omega
        a1, a2 = self._accel(t1, t2, w1, w2)
        b1, b2 = self._accel(t1 + 0.5 * h * w1, t2 + 0.5 * h * w2, w1 + 0.5 * h * a1, w2 + 0.5 * h * a2)
        v1, v2 = w1 + 0.5 * h * a1, w2 + 0.5 * h * a2
        c1, c2 = self._accel(t1 + 0.5 * h * v1, t2 + 0.5 * h * v2, w1 + 0.5 * h * b1, w2 + 0.5 * h * b2)
        u1, u2 = w1 + 0.5 * h * b1, w2 + 0.5 * h * b2
        s1, s2 = w1 + h * c1, w2 + h * c2
        d1, d2 = self._accel(t1 + h * u1, t2 + h * u2, s1, s2)
        self.theta = [t1 + h / 6.0 * (w1 + 2.0 * v1 + 2.0 * u1 + s1), t2 + h / 6.0 * (w2 + 2.0 * v2 + 2.0 * u2 + s2)]
        self.omega = [w1 + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1), w2 + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)]


def reference_torque_Nm_for(leg: LegParameters, config: CableRobotConfig, motion: ReferenceMotion, n_steps: int) -> np.ndarray:
    """:func:`reference_torque_Nm` for a simulator's (true) leg and innate model."""
    return reference_torque_Nm(n_steps, config.period_s, leg, config.innate, motion)
