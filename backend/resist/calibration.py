"""Calibration of the innate joint torques tau_m (seed 001, eqs. 17, 19-20, 43-44).

Before training, with the patient relaxed (tau_p = 0), the cables drive the leg
through the reference motion of eq. 43 in passive mode (alpha = 0, K_tau = 0,
beta = 0: the error dynamics of eq. 44) while tau_net is logged. Every sample
then gives (eq. 17 solved for tau_m; the paper announces that equation but
does not print it)::

    tau_m(k) = tau_net(k) + C'' omega(k) + K theta(k) + g(k) - B(k) f(k)

and tau_m is fitted by regularised least squares with the structure of eq. 19::

    phi_j = phi_1j(theta_j) + phi_2j(theta_3) - phi_3j(theta_j) omega_j
            - phi_4j(theta_3) omega_3 + phi_5j(theta_1, theta_2, omega_1, omega_2)

The paper's phi functions (Fig. 3) are missing, so the fit uses a generic
basis for each: one-sided quadratic hinges ``max(0, kappa - x)^2`` and
``max(0, x - kappa)^2`` at knots spread over the calibrated range of x (they
can represent a torque that is zero inside the range of motion and grows
beyond a threshold without knowing the threshold), the same hinges (and a
constant) times omega for the damping terms, and ``1, theta_1, theta_2,
omega_1, omega_2`` for phi_5. Inputs are clamped to the calibrated ranges when
the fit is evaluated (no extrapolation of the quadratics).

:class:`InnateTorqueFit` is a small dataclass with ``to_dict``/``from_dict``
for the patient profile (JSON).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.resist.controller import CableController, ControllerConfig
from backend.resist.estimation import innate_torque_samples
from backend.resist.impedance import ImpedanceGains
from hardware.plants.cable_leg import ReferenceMotion

__all__ = [
    "InnateTorqueFit",
    "CalibrationResult",
    "CalibrationError",
    "fit_innate_torque",
    "calibrate",
    "FIT_VERSION",
    "CALIBRATION_MOTION",
]

FIT_VERSION = 1

#: The calibration manoeuvre: eq. 43 cycles with per-cycle hip and knee scales (10 cycles,
#: 20 s). The paper asks for "a wide range of the theta and theta-dot of the therapy"; eq. 43
#: alone ties the knee to the hip (one path), from which phi_1j(theta_j) and phi_2j(theta_3)
#: cannot be told apart. The scales are a choice: pairs of hip and knee amplitudes from
#: small to large, so the fit sees the joints move independently. The hip goes to at most
#: 0.6 of eq. 43's 60 deg: with the full hip swing the cables saturate at F_max with Table 3's
#: geometry and the knee swings to about 100 deg against a 45 deg reference (a patient with a
#: smaller knee range would fault); at 0.6 it stays under 50 deg (seed 0: 2..48 deg), and
#: the held-out fit error falls (knee 0.017 -> 0.007 N m against the truth). The hip's
#: innate torque is zero over the therapy's range (Fig. 7), so its smaller span costs nothing.
_HIP_MAX_SCALE = 0.6
CALIBRATION_MOTION = ReferenceMotion(
    hip_scales=tuple(_HIP_MAX_SCALE * s for s in (1.0, 0.6, 0.3, 0.8, 0.15, 0.45, 1.0, 0.25, 0.7, 0.5)),
    knee_scales=(1.0, 0.25, 0.9, 0.5, 0.8, 1.0, 0.4, 0.6, 0.15, 0.7),
)


class CalibrationError(ValueError):
    """Calibration data that cannot give a fit."""


def _hinges(x: float, knots) -> list[float]:
    out = []
    for k in knots:
        d = x - k
        out.append(d * d if d < 0 else 0.0)
        out.append(d * d if d > 0 else 0.0)
    return out


@dataclass(frozen=True)
class InnateTorqueFit:
    """A fitted tau_m model with the structure of eq. 19.

    Attributes
    ----------
    knots_rad : ((...), (...), (...))
        Hinge knots for theta_1, theta_2 and theta_3.
    ranges : ((lo, hi) x 6)
        Calibrated ranges of theta_1, theta_2, theta_3, omega_1, omega_2,
        omega_3 and their use: inputs are clamped to them.
    coef_hip, coef_knee : tuples
        Coefficients of the basis (:meth:`features`) for phi_1 and phi_2.
    rms_residual_Nm : (float, float)
        RMS fit error on the calibration data.
    n_samples : int
        Samples used.
    """

    knots_rad: tuple
    ranges: tuple
    coef_hip: tuple
    coef_knee: tuple
    rms_residual_Nm: tuple
    n_samples: int
    version: int = FIT_VERSION

    def _clamped(self, t1, t2, w1, w2):
        r = self.ranges
        t1 = min(max(t1, r[0][0]), r[0][1])
        t2 = min(max(t2, r[1][0]), r[1][1])
        t3 = min(max(t1 + t2, r[2][0]), r[2][1])
        w1 = min(max(w1, r[3][0]), r[3][1])
        w2 = min(max(w2, r[4][0]), r[4][1])
        w3 = min(max(w1 + w2, r[5][0]), r[5][1])
        return t1, t2, t3, w1, w2, w3

    def features(self, t1: float, t2: float, w1: float, w2: float) -> tuple[list[float], list[float]]:
        """Basis values for the hip (phi_1) and the knee (phi_2) at one state."""
        t1, t2, t3, w1, w2, w3 = self._clamped(t1, t2, w1, w2)
        k1, k2, k3 = self.knots_rad
        h1, h2, h3 = _hinges(t1, k1), _hinges(t2, k2), _hinges(t3, k3)
        common = h3 + [-w3] + [-w3 * v for v in h3] + [1.0, t1, t2, w1, w2]
        hip = h1 + [-w1] + [-w1 * v for v in h1] + common
        knee = h2 + [-w2] + [-w2 * v for v in h2] + common
        return hip, knee

    def evaluate(self, t1: float, t2: float, w1: float, w2: float) -> tuple[float, float]:
        """tau_m_hat = (phi_1, phi_2) at one state, N m."""
        hip, knee = self.features(t1, t2, w1, w2)
        return (sum(a * b for a, b in zip(hip, self.coef_hip)), sum(a * b for a, b in zip(knee, self.coef_knee)))

    def evaluate_many(self, theta_rad, omega_rad_per_s) -> np.ndarray:
        """tau_m_hat for arrays of states, shape (n, 2)."""
        th, om = np.asarray(theta_rad, dtype=float), np.asarray(omega_rad_per_s, dtype=float)
        return np.array([self.evaluate(*th[k], *om[k]) for k in range(th.shape[0])]).reshape(-1, 2)

    def to_dict(self) -> dict:
        """JSON-ready form for the patient profile."""
        return {
            "version": self.version,
            "model": "seed-001 eq. 19, hinge-quadratic basis",
            "knots_rad": [list(k) for k in self.knots_rad],
            "ranges": [list(r) for r in self.ranges],
            "coef_hip": list(self.coef_hip),
            "coef_knee": list(self.coef_knee),
            "rms_residual_Nm": list(self.rms_residual_Nm),
            "n_samples": self.n_samples,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "InnateTorqueFit":
        """Inverse of :meth:`to_dict`; checks shapes and finiteness.

        Raises
        ------
        CalibrationError
            Malformed or from another version.
        """
        try:
            if int(data.get("version", -1)) != FIT_VERSION:
                raise CalibrationError(f"innate-torque fit version {data.get('version')!r} is not {FIT_VERSION}")
            knots = tuple(tuple(float(v) for v in k) for k in data["knots_rad"])
            ranges = tuple((float(r[0]), float(r[1])) for r in data["ranges"])
            fit = cls(knots, ranges, tuple(float(v) for v in data["coef_hip"]), tuple(float(v) for v in data["coef_knee"]),
                      tuple(float(v) for v in data["rms_residual_Nm"]), int(data["n_samples"]))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            if isinstance(exc, CalibrationError):
                raise
            raise CalibrationError(f"malformed innate-torque fit: {exc}") from None
        n = len(fit.features(0.0, 0.0, 0.0, 0.0)[0])
        if len(knots) != 3 or len(ranges) != 6 or len(fit.coef_hip) != n or len(fit.coef_knee) != n:
            raise CalibrationError("innate-torque fit has the wrong number of knots, ranges or coefficients")
        values = [v for k in knots for v in k] + [v for r in ranges for v in r] + list(fit.coef_hip) + list(fit.coef_knee)
        if not all(math.isfinite(v) for v in values):
            raise CalibrationError("innate-torque fit holds non-finite numbers")
        return fit


def fit_innate_torque(theta_rad, omega_rad_per_s, tau_m_Nm, n_knots: int = 12, ridge: float = 1e-6) -> InnateTorqueFit:
    """Fit eq. 19 to logged (theta, omega, tau_m) of a relaxed patient.

    Parameters
    ----------
    theta_rad, omega_rad_per_s, tau_m_Nm : array_like, shape (n, 2)
        Logged joint states and innate torques (:func:`~backend.resist.estimation.innate_torque_samples`).
    n_knots : int
        Hinge knots per angle, evenly spread over its 2nd-98th percentile range.
    ridge : float
        Ridge weight relative to the mean squared (unit-scaled) feature.

    Returns
    -------
    InnateTorqueFit

    Raises
    ------
    CalibrationError
        Too few or non-finite samples, or no motion.
    """
    th = np.asarray(theta_rad, dtype=float)
    om = np.asarray(omega_rad_per_s, dtype=float)
    tm = np.asarray(tau_m_Nm, dtype=float)
    if th.ndim != 2 or th.shape[1] != 2 or om.shape != th.shape or tm.shape != th.shape:
        raise CalibrationError("theta, omega and tau_m must all have shape (n, 2)")
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(om)) and np.all(np.isfinite(tm))):
        raise CalibrationError("calibration data holds non-finite values")
    if int(n_knots) != n_knots or n_knots < 1:
        raise CalibrationError(f"n_knots must be a positive integer, got {n_knots!r}")
    n = th.shape[0]
    t3, w3 = th.sum(axis=1), om.sum(axis=1)
    cols = [th[:, 0], th[:, 1], t3]
    if n < 50:
        raise CalibrationError(f"{n} calibration samples are too few (need >= 50)")
    spans = [float(np.ptp(c)) for c in cols]
    if min(spans[:2]) < 1e-3:
        raise CalibrationError("the calibration manoeuvre did not move both joints")
    knots = tuple(tuple(np.linspace(*np.percentile(c, [2.0, 98.0]), n_knots).tolist()) for c in cols)
    ranges = tuple((float(c.min()), float(c.max())) for c in (th[:, 0], th[:, 1], t3, om[:, 0], om[:, 1], w3))
    draft = InnateTorqueFit(knots, ranges, (), (), (0.0, 0.0), n)
    feats = [draft.features(*th[k], *om[k]) for k in range(n)]
    coefs, rms = [], []
    for j in range(2):
        X = np.array([f[j] for f in feats])
        scale = np.sqrt((X * X).mean(axis=0))
        scale[scale == 0] = 1.0
        Xs = X / scale
        lam = ridge * n
        w = np.linalg.solve(Xs.T @ Xs + lam * np.eye(Xs.shape[1]), Xs.T @ tm[:, j]) / scale
        coefs.append(tuple(float(v) for v in w))
        rms.append(float(np.sqrt(np.mean((X @ w - tm[:, j]) ** 2))))
    return InnateTorqueFit(knots, ranges, coefs[0], coefs[1], (rms[0], rms[1]), n)


@dataclass(frozen=True)
class CalibrationResult:
    """The fit and the log of the manoeuvre.

    ``tau_d_Nm`` is the commanded cable torque of the passive run: the paper's
    tau_r (eq. 45), which its patient-torque generator (eqs. 46-49) scales.
    """

    fit: InnateTorqueFit
    t_s: np.ndarray
    theta_rad: np.ndarray
    omega_rad_per_s: np.ndarray
    tau_net_Nm: np.ndarray
    forces_N: np.ndarray
    tau_m_Nm: np.ndarray
    tau_d_Nm: np.ndarray
    rms_tracking_error_rad: tuple


def calibrate(
    plant,
    config: ControllerConfig | None = None,
    duration_s: float = 20.0,
    n_knots: int = 12,
    motion: ReferenceMotion | None = CALIBRATION_MOTION,
) -> CalibrationResult:
    """Run the calibration manoeuvre on a plant and fit tau_m.

    Parameters
    ----------
    plant : object with ``measure()``, ``apply(forces_N)``, ``advance(duration_s)``
        The robot with a relaxed patient (e.g. :class:`~hardware.sim.cable_robot.CableRobotSimulator`).
    config : ControllerConfig, optional
        Its limits, geometry and range of motion are used; the gains are
        replaced by the passive ones (eq. 44, with the config's M_d, C_d, K_d).
    motion : ReferenceMotion or None
        The manoeuvre (:data:`CALIBRATION_MOTION`); None: the config's reference.
    duration_s : float
        Length of the manoeuvre.
    n_knots : int
        See :func:`fit_innate_torque`.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    GainError, LimitsError, GeometryError, ConfigError
        Before any motion, if the configuration is invalid.
    CalibrationError
        If the data cannot be fitted.
    """
    base = config or ControllerConfig()
    g = base.gains
    passive = ImpedanceGains.passive(g.M_d_Nms2_per_rad, g.C_d_Nms_per_rad, g.K_d_Nm_per_rad)
    cfg = ControllerConfig(passive, base.limits, base.period_s, base.leg, base.cables, motion or base.reference,
                           base.range_of_motion_rad, base.initial_forces_N, None, base.min_singular_value_m)
    ctrl = CableController(cfg)  # validates before anything moves
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise CalibrationError(f"calibration duration must be positive, got {duration_s!r}")
    n = max(1, round(duration_s / cfg.period_s))
    # tau_net(k) arrives with measurement k+1: one extra sample closes the log.
    meas = np.empty((n + 1, 11))
    tau_d = np.empty((n, 2))
    theta_d = np.empty((n, 2))
    for k in range(n + 1):
        m = plant.measure()
        meas[k] = m
        if k == n:
            break
        out = ctrl.step(m)
        tau_d[k] = out.tau_d_Nm
        theta_d[k] = out.theta_d_rad
        plant.apply(out.forces_N)
        plant.advance(cfg.period_s)
    theta, omega = meas[:n, 1:3], meas[:n, 3:5]
    tau_net = meas[1:, 5:7]  # sample k's reading, delivered at k+1
    forces = meas[1:, 7:11]  # forces applied during sample k
    tau_m = innate_torque_samples(tau_net, theta, omega, forces, cfg.leg, cfg.cables)
    fit = fit_innate_torque(theta, omega, tau_m, n_knots=n_knots)
    err = theta_d - theta
    return CalibrationResult(fit, meas[:n, 0].copy(), theta.copy(), omega.copy(), tau_net.copy(), forces.copy(),
                             tau_m, tau_d, tuple(float(v) for v in np.sqrt(np.mean(err**2, axis=0))))
