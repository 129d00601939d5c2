"""Prediction-error identification of the leg (eqs. 14-17 of ``003_3819591f1792dd56.txt``).

The predictor is eq. 15 with the steady-state Kalman gain: for a model
``x(k+1) = Ad x(k) + Bd u(k) + v(k)``, ``y(k) = C x(k) + w(k)`` (eq. 14) with
``v = -Bd n_u`` (the load cell's white noise, std ``force_noise_std_N``,
enters like a force the leg did not feel) and ``w`` the displacement noise,
``y_hat(k+1) = C x_hat(k+1)``,
``x_hat(k+1) = Ad x_hat(k) + Bd u(k) + K (y(k) - C x_hat(k))``.  It is an LTI
filter of ``(u, y)``, run in modal coordinates with compiled first-order
filters.  The 9 log-parameters are fitted by ``scipy.optimize.least_squares``
(Levenberg-Marquardt on the prediction errors, each record's weighted by its
innovation standard deviation: eq. 17's Gauss-Newton step is the undamped
case), with a finite-difference Jacobian evaluated as one batch (sharing the
base point's Kalman gain: the gain's own parameter dependence is second order
when, as here, the process noise is small).  A trial parameter vector whose
model or predictor diverges gets a bounded, finite prediction, so its residual
is large and the optimiser steps back (:func:`_bounded_prediction`).

Three things the paper does not do, because the issue's check found them
necessary for honest numbers:

* **Pooling.** Records from several configurations are fitted together with
  shared K, C, J (each record keeps its own pose, linearisation and noise).
* **The nonlinear model where it matters.** At 1 cm the linearisation error
  (0.1-0.3 mm) biases K1 and C1 by more than their Cramer-Rao spread.  After a
  linear fit, the fit is repeated on ``y - D(p)`` where
  ``D(p) = d_nonlinear(p, u) - d_linear(p, u)`` is the nonlinear model's
  departure from its linearisation for the measured force, recomputed from the
  latest estimate until the estimate stops moving (a defect correction).  At
  its fixed point the residual is that of the nonlinear model itself.
* **Honest uncertainty.** The covariance is the Cramer-Rao bound from the
  prediction-error Jacobian and, as the measured model-error term, a
  sandwich (Newey-West, Bartlett window of ``HAC_LAG_S``) estimate that widens
  it when the residuals are coloured; each standard error is the larger of the
  two.  A Gaussian prior on log J (the geometric inertia estimates, Table 8)
  enters as extra residual rows.  A parameter whose data-only relative
  standard error exceeds the threshold (30 %) is flagged unidentifiable.
  A direction of the parameters that neither the data nor the prior pin (a
  short record in one pose) gets the standard error ``UNPINNED_STD_LOG``,
  large but finite, never the zero variance of a pseudo-inverse: the
  covariance is always finite, symmetric and positive definite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.optimize import least_squares
from scipy.signal import butter, filtfilt, lfilter

from backend.identification.records import Record
from backend.identification.result import (
    UNITS,
    EquivalentImpedance,
    IdentificationResult,
    ParameterEstimate,
    RecordFit,
)
from backend.identification.subject import InertiaPrior, Subject
from hardware.plants.leg3dof import (
    PARAMETER_NAMES,
    TABLE3_NOMINAL,
    LegParameters,
    discretize_zoh,
    equivalent_foot_impedance,
    foot_jacobian,
    foot_model_matrices,
    linearize,
    mass_matrix,
    simulate_nonlinear,
)

__all__ = [
    "IdentificationError",
    "fit_pooled",
    "fit_single",
    "fit_foot_model",
    "fit_foot_models_by_configuration",
    "predict_displacement",
    "estimate_noise_std",
    "fisher_information",
    "Leg3DofFamily",
    "FootModelFamily",
    "UNIDENTIFIABLE_REL_STD",
    "DEFAULT_FORCE_NOISE_STD_N",
    "HAC_LAG_S",
    "UNPINNED_STD_LOG",
    "PREDICTION_BOUND",
]

#: Relative standard error above which a parameter is reported unidentifiable.
UNIDENTIFIABLE_REL_STD = 0.30
#: Load-cell noise assumed for the Kalman predictor when none is given (the rig simulator's).
DEFAULT_FORCE_NOISE_STD_N = 0.5
#: Lag window of the sandwich covariance: the leg's slow modes decay in about 0.2-0.4 s.
HAC_LAG_S = 0.2
#: Standard error (log-parameters, i.e. relative) of a direction the data and prior do not pin:
#: a factor e^10 (2e4) either way, far above any threshold, finite so the covariance stays usable.
UNPINNED_STD_LOG = 10.0
#: Bound of a prediction, in multiples of the record's largest measured |y|: a trial
#: parameter vector whose model diverges is predicted at the bound (see _bounded_prediction).
PREDICTION_BOUND = 100.0
#: Relative step of the finite-difference Jacobian in log-parameters.
_FD_STEP = 1e-6

ProgressFn = Callable[[str, float], None]


class IdentificationError(ValueError):
    """The identification cannot run on this input (the message says why)."""


# -- model families -----------------------------------------------------------------------------
class Leg3DofFamily:
    """The linearised 3-DOF leg per record pose; parameters are log(K, C, J)."""

    names = PARAMETER_NAMES
    nonlinear_capable = True

    def __init__(self, subject: Subject, poses: Sequence[np.ndarray]):
        self.subject = subject
        g = subject.geometry
        self.poses = [np.asarray(p, dtype=float) for p in poses]
        self._mass0, self._grav, self._jac, self._C = [], [], [], []
        for pose in self.poses:
            lin = linearize(g, TABLE3_NOMINAL, pose)
            self._mass0.append(mass_matrix(g, np.zeros(3), pose))
            # K_eff - K: the gravity stiffness (independent of K, C, J).
            self._grav.append(lin.stiffness - np.diag(TABLE3_NOMINAL.stiffness))
            self._jac.append(foot_jacobian(g, pose))
            self._C.append(lin.C[0].copy())
        tri = np.tril(np.ones((3, 3)))
        # L^T diag(J) L = sum_a J_a outer(L[a], L[a]).
        self._jbasis = np.einsum("ai,ak->aik", tri, tri)

    def output_row(self, r: int) -> np.ndarray:
        return self._C[r]

    def continuous(self, theta: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
        p = np.exp(theta)
        K, C, J = p[:, :3], p[:, 3:6], p[:, 6:9]
        M = self._mass0[r][None] + np.einsum("pa,aik->pik", J, self._jbasis)
        Minv = np.linalg.inv(M)
        Keff = self._grav[r][None] + K[:, :, None] * np.eye(3)[None]
        P = theta.shape[0]
        A = np.zeros((P, 6, 6))
        A[:, :3, 3:] = np.eye(3)
        A[:, 3:, :3] = -Minv @ Keff
        A[:, 3:, 3:] = -Minv * C[:, None, :]
        B = np.zeros((P, 6, 1))
        B[:, 3:, 0] = -Minv @ self._jac[r]
        return A, B

    def defect(self, theta: np.ndarray, r: int, force_N: np.ndarray, period_s: float) -> np.ndarray:
        """Nonlinear minus linear displacement for this force at these parameters."""
        d_nl, d_lin = self._nonlinear(theta, r, force_N, period_s, True)
        return d_nl - d_lin

    def simulate(self, theta: np.ndarray, r: int, force_N: np.ndarray, period_s: float) -> np.ndarray:
        return self._nonlinear(theta, r, force_N, period_s, False)

    def _nonlinear(self, theta, r, force_N, period_s, return_linear):
        params = LegParameters.from_vector(np.exp(theta))
        try:
            return simulate_nonlinear(self.subject.geometry, params, self.poses[r], force_N, period_s, return_linear=return_linear)
        except ValueError as exc:
            raise IdentificationError(f"record {r + 1}: {exc}; try --linear or a smaller excitation") from None


class FootModelFamily:
    """Eq. 1's 1-DOF foot (M, C, K), the same for every record; parameters are log(M, C, K)."""

    names = ("M", "C", "K")
    nonlinear_capable = False

    def __init__(self, n_records: int):
        self.n_records = n_records
        self._C = np.array([1.0, 0.0])

    def output_row(self, r: int) -> np.ndarray:
        return self._C

    def continuous(self, theta: np.ndarray, r: int):
        p = np.exp(theta)
        A, B, _ = foot_model_matrices(p[:, 0], p[:, 1], p[:, 2])
        return A, B


# -- the predictor ------------------------------------------------------------------------------
def _kalman_gain(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, force_var: float, disp_var: float) -> np.ndarray:
    n = Ad.shape[0]
    if force_var <= 0:
        return np.zeros(n)
    Q = force_var * (Bd @ Bd.T) + 1e-30 * np.eye(n)
    try:
        P = solve_discrete_are(Ad.T, C[:, None], Q, np.array([[disp_var]]))
    except (np.linalg.LinAlgError, ValueError):
        return np.zeros(n)
    return (Ad @ P @ C) / (C @ P @ C + disp_var)


def _filter_output(F: np.ndarray, b: np.ndarray, g: np.ndarray, C: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``C x_k`` for ``x_{k+1} = F x_k + b u_k + g y_k``, ``x_0 = 0``."""
    lam, V = np.linalg.eig(F)
    n = u.size
    if np.linalg.cond(V) > 1e8:  # nearly defective: plain recursion
        x = np.zeros(F.shape[0])
        out = np.empty(n)
        for k in range(n):
            out[k] = C @ x
            x = F @ x + b * u[k] + g * y[k]
        return out
    Vinv = np.linalg.inv(V)
    bm, gm, cm = Vinv @ b, Vinv @ g, C @ V
    out = np.zeros(n)
    used = np.zeros(lam.size, dtype=bool)
    for i in range(lam.size):
        if used[i]:
            continue
        used[i] = True
        if abs(lam[i].imag) <= 1e-13 * max(1.0, abs(lam[i])):
            s = bm[i].real * u + gm[i].real * y
            z = lfilter([0.0, 1.0], [1.0, -lam[i].real], s)
            out += cm[i].real * z
            continue
        partner = np.flatnonzero(~used & (np.abs(lam - lam[i].conj()) <= 1e-10 * abs(lam[i])))
        if partner.size:
            used[partner[0]] = True
            weight = 2.0
        else:
            weight = 1.0
        s = bm[i] * u + gm[i] * y
        z = lfilter([0.0, 1.0], [1.0, -lam[i]], s)
        out += weight * (cm[i] * z).real
    return out


@dataclass
class _Prepared:
    """Per-record data the residual needs."""

    u: np.ndarray
    y: np.ndarray
    period_s: float
    n_est: int
    sigma_m: float
    force_var: float
    noise_var: float
    defect: np.ndarray


def _predict_batch(family, theta: np.ndarray, r: int, rec: _Prepared, n: int, *, shared_gain: bool = False) -> np.ndarray:
    """One-step predictions (P, n) for P parameter sets on record r (first n samples).

    ``shared_gain``: the Kalman gain of ``theta[0]`` for all sets (the
    finite-difference Jacobian then leaves out the gain's own, second-order,
    dependence on the parameters; the residual itself always uses its exact gain).

    A set whose model is not finite (``exp(theta)`` overflows, or its
    discretisation does) or whose predictor diverges gets the prediction
    bound of :func:`_bounded_prediction` instead of NaN or inf.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        ok = np.all(np.isfinite(np.exp(theta)), axis=1)
    out = np.full((theta.shape[0], n), np.inf)
    if not ok.any():
        return _bounded_prediction(out, rec)
    # Non-finite sets are replaced by a finite one for the batched linear
    # algebra (one NaN would spoil the batch's inverse and exponential).
    safe = np.where(ok[:, None], theta, theta[np.argmax(ok)][None])
    with np.errstate(all="ignore"):
        A, B = family.continuous(safe, r)
        ok &= np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(B), axis=(1, 2))
        A = np.where(ok[:, None, None], A, 0.0)
        B = np.where(ok[:, None, None], B, 0.0)
        Ad, Bd = discretize_zoh(A, B, rec.period_s)
    ok &= np.all(np.isfinite(Ad), axis=(1, 2)) & np.all(np.isfinite(Bd), axis=(1, 2))
    C = family.output_row(r)
    u, y = rec.u[:n], (rec.y - rec.defect)[:n]
    K = None
    for p in np.flatnonzero(ok):
        if K is None or not shared_gain:
            K = _kalman_gain(Ad[p], Bd[p], C, rec.force_var, rec.noise_var)
        F = Ad[p] - np.outer(K, C)
        try:
            with np.errstate(all="ignore"):
                out[p] = _filter_output(F, Bd[p, :, 0], K, C, u, y)
        except np.linalg.LinAlgError:
            out[p] = np.inf
    return _bounded_prediction(out + rec.defect[:n], rec)


def _bounded_prediction(pred: np.ndarray, rec: _Prepared) -> np.ndarray:
    """Predictions clipped to ``±PREDICTION_BOUND`` times the record's peak ``|y|``; NaN and inf to the bound.

    A trial parameter vector of the optimiser can make the model diverge
    (an unstable or overflowing predictor, a NaN from a non-finite model).
    Its residual must stay finite: a NaN ends the fit (the predictor's
    eigen-decomposition refuses it, and MINPACK's Levenberg-Marquardt,
    ``lmder``, cannot compare a NaN sum of squares), while a step whose sum
    of squares rises is simply rejected and the trust region shrunk.  A clipped sample's weighted residual is at
    least ``99 |y|_max / sigma`` (some 10^3 at the paper's 1/20 noise
    ratio), so a diverged prediction costs far more than any fit's residual
    while no prediction within a hundred times the measured range is
    touched.  The rule is a penalty, not a model: at an accepted estimate no
    prediction is clipped.
    """
    bound = PREDICTION_BOUND * max(float(np.max(np.abs(rec.y))), rec.sigma_m)
    pred = np.nan_to_num(pred, nan=bound, posinf=bound, neginf=-bound)
    return np.clip(pred, -bound, bound)


def estimate_noise_std(signal: np.ndarray) -> float:
    """White-noise standard deviation of a smooth signal from its 4th differences (robust, MAD).

    The 4th difference of white noise has variance 70 sigma^2; a leg's
    displacement sampled at 1 kHz is so smooth that its own 4th difference is
    far below any sensor noise.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(20000) * 1e-3
    >>> round(estimate_noise_std(np.sin(t) + rng.normal(0, 0.01, t.size)), 3)
    0.01
    """
    d4 = np.diff(np.asarray(signal, dtype=float), n=4)
    if d4.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d4 - np.median(d4))) / math.sqrt(70.0))


# -- the fit ------------------------------------------------------------------------------------
def _prepare(records: Sequence[Record], validation_fraction: float, force_noise_std_N: float) -> list[_Prepared]:
    out = []
    for rec in records:
        n = rec.n_samples
        n_est = n if validation_fraction <= 0 else int(round(n * (1.0 - validation_fraction)))
        if n_est < 100:
            raise IdentificationError(f"record {rec.source or rec.configuration.label}: too short to fit ({n_est} samples)")
        y = np.asarray(rec.displacement_m, dtype=float)
        scale = float(np.sqrt(np.mean(y**2)))
        if scale == 0.0:
            raise IdentificationError(f"record {rec.source or rec.configuration.label}: the displacement is identically zero")
        noise = max(estimate_noise_std(y), 1e-6 * scale, 1e-12)
        out.append(
            _Prepared(
                u=np.asarray(rec.force_N, dtype=float),
                y=y,
                period_s=rec.period_s,
                n_est=n_est,
                sigma_m=noise,
                force_var=force_noise_std_N**2,
                noise_var=noise**2,
                defect=np.zeros(n),
            )
        )
    return out


class _Objective:
    """Weighted prediction errors plus prior rows, with a batched finite-difference Jacobian."""

    def __init__(self, family, prepared: list[_Prepared], prior_rows):
        self.family = family
        self.prepared = prepared
        self.prior_rows = prior_rows  # (index array, centre, std) in log space, or None
        self._cache_key = None
        self._cache = None

    def _residuals(self, thetas: np.ndarray) -> np.ndarray:
        parts = []
        for r, rec in enumerate(self.prepared):
            pred = _predict_batch(self.family, thetas, r, rec, rec.n_est, shared_gain=True)
            parts.append((rec.y[None, : rec.n_est] - pred) / rec.sigma_m)
        if self.prior_rows is not None:
            idx, centre, std = self.prior_rows
            parts.append((thetas[:, idx] - centre) / std)
        return np.concatenate(parts, axis=1)

    def _evaluate(self, theta: np.ndarray):
        key = theta.tobytes()
        if key != self._cache_key:
            n = theta.size
            thetas = np.repeat(theta[None], n + 1, axis=0)
            thetas[1:] += np.eye(n) * _FD_STEP
            res = self._residuals(thetas)
            self._cache = (res[0], (res[1:] - res[0]).T / _FD_STEP)
            self._cache_key = key
        return self._cache

    def invalidate(self) -> None:
        """Forget the cached evaluation (after the weights or the defects change)."""
        self._cache_key = None

    def fun(self, theta):
        return self._evaluate(theta)[0]

    def jac(self, theta):
        return self._evaluate(theta)[1]


def _bartlett_sandwich(g: np.ndarray, lag: int) -> np.ndarray:
    """``sum_l w_l sum_k g_k g_{k-l}^T`` with Bartlett weights, by FFT (g is (n, p))."""
    n, p = g.shape
    lag = min(lag, n - 1)
    nfft = 1 << int(math.ceil(math.log2(n + lag + 1)))
    G = np.fft.rfft(g, n=nfft, axis=0)
    w = np.zeros(nfft)
    ls = np.arange(lag + 1)
    w[: lag + 1] = 1.0 - ls / (lag + 1.0)
    w[nfft - lag:] = w[1 : lag + 1][::-1]
    W = np.fft.rfft(w).real  # symmetric window: real spectrum
    weights = np.full(G.shape[0], 2.0)
    weights[0] = 1.0
    if nfft % 2 == 0:
        weights[-1] = 1.0
    S = np.einsum("f,fi,fj->ij", weights * W, G, G.conj()).real / nfft
    return 0.5 * (S + S.T)


def _bounded_inverse(H: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric information matrix with its eigenvalues floored at ``UNPINNED_STD_LOG**-2``.

    A pseudo-inverse drops the directions with no information, giving them
    zero variance (as if known exactly), and one of round-off's slightly
    negative eigenvalues gives a negative variance; both end in a zero, NaN
    or infinite standard error.  Here they get the variance
    ``UNPINNED_STD_LOG**2`` instead; better-pinned directions are inverted
    as they are.  The result is symmetric positive definite.
    """
    H = 0.5 * (H + H.T)
    lam, V = np.linalg.eigh(H)
    inv = (V / np.maximum(lam, UNPINNED_STD_LOG**-2)) @ V.T
    return 0.5 * (inv + inv.T)


def _fit_core(
    family,
    records: Sequence[Record],
    *,
    initial: np.ndarray,
    prior_rows,
    nonlinear: bool,
    validation_fraction: float,
    force_noise_std_N: float,
    threshold: float,
    max_outer: int,
    progress: ProgressFn | None,
    model_name: str,
    tol: float,
):
    report = progress or (lambda stage, fraction: None)
    prepared = _prepare(records, validation_fraction, force_noise_std_N)
    theta = np.log(np.asarray(initial, dtype=float))
    objective = _Objective(family, prepared, prior_rows)
    converged = True
    iterations = 0
    notes = []
    use_nl = nonlinear and family.nonlinear_capable
    outer_total = (max_outer if use_nl else 0) + 1
    last_std = None
    for outer in range(outer_total):
        report("fit", outer / outer_total)
        sol = least_squares(objective.fun, theta, jac=objective.jac, method="lm", xtol=tol, ftol=tol, gtol=tol, max_nfev=200 * theta.size)
        iterations += int(sol.nfev)
        if not sol.success:
            converged = False
        moved = sol.x - theta
        theta = sol.x
        # Innovation std of each record at this estimate: the weights of the next pass.
        for r, rec in enumerate(prepared):
            pred = _predict_batch(family, theta[None], r, rec, rec.n_est)[0]
            rec.sigma_m = max(float(np.sqrt(np.mean((rec.y[: rec.n_est] - pred) ** 2))), 1e-15)
        objective.invalidate()
        if not use_nl:
            break
        if outer > 0 and last_std is not None and np.all(np.abs(moved) <= 0.02 * last_std + 1e-9):
            break
        if outer == outer_total - 1:
            notes.append("nonlinear correction stopped at its iteration limit")
            break
        for r, rec in enumerate(prepared):
            rec.defect = family.defect(theta, r, rec.u, rec.period_s)
        objective.invalidate()
        _, Jn = objective._evaluate(theta)
        with np.errstate(all="ignore"):
            last_std = np.sqrt(np.abs(np.diag(np.linalg.pinv(Jn.T @ Jn))))
    report("uncertainty", 0.9)
    res, Jn = objective._evaluate(theta)
    n_data = sum(rec.n_est for rec in prepared)
    Jd, ed = Jn[:n_data], res[:n_data]
    with np.errstate(all="ignore"):
        H_data = Jd.T @ Jd
    # A parameter whose predictions blew up at the estimate has no usable
    # derivative: it counts as unpinned (its column dropped), not as a NaN.
    broken = ~(np.all(np.isfinite(Jd), axis=0) & np.all(np.isfinite(H_data), axis=0))
    if broken.any():
        Jd = np.where(broken[None, :], 0.0, Jd)
        H_data = Jd.T @ Jd
        notes.append("no finite sensitivity at the estimate for " + ", ".join(n for n, b in zip(family.names, broken) if b))
    ed = np.where(np.isfinite(ed), ed, 0.0)
    P_prior = np.zeros_like(H_data)
    if prior_rows is not None:
        idx, _, std = prior_rows
        P_prior[idx, idx] = 1.0 / np.asarray(std) ** 2
    H = H_data + P_prior
    Hinv = _bounded_inverse(H)
    S = np.zeros_like(H)
    start = 0
    for rec in prepared:
        g = Jd[start : start + rec.n_est] * ed[start : start + rec.n_est, None]
        S += _bartlett_sandwich(g, int(round(HAC_LAG_S / rec.period_s)))
        start += rec.n_est
    cov_cr = Hinv
    cov_hac = Hinv @ (S + P_prior) @ Hinv
    # Both diagonals are positive (cov_cr's is at least 1/lambda_max(H)); the
    # sandwich may widen an unpinned direction, never past the cap.
    var = np.minimum(np.maximum(np.diag(cov_cr), np.diag(cov_hac)), UNPINNED_STD_LOG**2)
    std_log = np.sqrt(var)
    # The data alone, inverted exactly (a floor there would act as a prior and
    # make a parameter correlated with an unpinned one look pinned) when they
    # pin every direction; otherwise no parameter is trusted on the data alone.
    # Capped like the posterior: a cap above any threshold keeps the flags.
    if np.linalg.matrix_rank(H_data, tol=1e-10 * np.max(np.abs(H_data))) == H_data.shape[0]:
        data_rel = np.minimum(np.sqrt(np.abs(np.diag(np.linalg.pinv(H_data)))), UNPINNED_STD_LOG)
    else:
        data_rel = np.full(theta.size, UNPINNED_STD_LOG)
    # Scale the reported covariance so its diagonal is the reported variance
    # (a congruence by a positive diagonal: still symmetric positive definite).
    scale = np.sqrt(var / np.diag(cov_cr))
    covariance = cov_cr * np.outer(scale, scale)
    values = np.exp(theta)
    params = {}
    for i, name in enumerate(family.names):
        rel = float(std_log[i])
        params[name] = ParameterEstimate(
            name=name,
            value=float(values[i]),
            std=float(values[i] * rel),
            rel_std=rel,
            data_rel_std=float(max(data_rel[i], rel)),
            identifiable=bool(max(data_rel[i], rel) <= threshold),
            unit=UNITS[name],
        )
    report("validation", 0.95)
    fits = []
    for r, (rec, raw) in enumerate(zip(prepared, records)):
        n = raw.n_samples
        pred_full = _predict_batch(family, theta[None], r, rec, n)[0]
        if use_nl:
            sim = family.simulate(theta, r, rec.u, rec.period_s)
        else:
            sim = _predict_batch_open_loop(family, theta, r, rec)
        innov = rec.y - pred_full
        est, val = slice(0, rec.n_est), slice(rec.n_est, n)
        fits.append(
            RecordFit(
                configuration=raw.configuration,
                n_samples=n,
                n_estimation=rec.n_est,
                rms_residual_m=float(np.sqrt(np.mean(innov[est] ** 2))),
                simulation_rms_m=float(np.sqrt(np.mean((rec.y[est] - sim[est]) ** 2))),
                validation_rms_m=float(np.sqrt(np.mean((rec.y[val] - sim[val]) ** 2))) if rec.n_est < n else None,
                noise_std_m=float(estimate_noise_std(rec.y)),
                t_s=np.asarray(raw.t_s, dtype=float),
                measured_m=rec.y,
                predicted_m=sim,
            )
        )
    report("done", 1.0)
    return theta, covariance, params, tuple(fits), converged, iterations, tuple(notes)


def _predict_batch_open_loop(family, theta: np.ndarray, r: int, rec: _Prepared) -> np.ndarray:
    A, B = family.continuous(theta[None], r)
    Ad, Bd = discretize_zoh(A, B, rec.period_s)
    C = family.output_row(r)
    return _filter_output(Ad[0], Bd[0, :, 0], np.zeros(C.size), C, rec.u, rec.y)


def _equivalents(subject: Subject, records, theta: np.ndarray, covariance: np.ndarray) -> tuple[EquivalentImpedance, ...]:
    seen, out = set(), []
    for rec in records:
        if rec.configuration.label in seen:
            continue
        seen.add(rec.configuration.label)
        pose = rec.configuration.angles_rad

        def triple(th):
            z = equivalent_foot_impedance(subject.geometry, LegParameters.from_vector(np.exp(th)), pose)
            return np.array([z.mass_kg, z.damping_N_s_per_m, z.stiffness_N_per_m])

        base = triple(theta)
        jac = np.empty((3, theta.size))
        for i in range(theta.size):
            step = np.zeros(theta.size)
            step[i] = 1e-5
            jac[:, i] = (triple(theta + step) - base) / 1e-5
        std = np.sqrt(np.abs(np.diag(jac @ covariance @ jac.T)))
        out.append(EquivalentImpedance(rec.configuration, *map(float, base), *map(float, std)))
    return tuple(out)


def _check_records(records: Sequence[Record]) -> None:
    if not records:
        raise IdentificationError("need at least one record")
    periods = [r.period_s for r in records]
    if max(periods) - min(periods) > 1e-3 * min(periods):
        raise IdentificationError("all records must share one sampling period")


def _resolve_prior(prior, subject: Subject) -> InertiaPrior | None:
    if prior == "subject":
        return subject.prior
    if prior is None or isinstance(prior, InertiaPrior):
        return prior
    raise IdentificationError("prior must be 'subject', None or an InertiaPrior")


def fit_pooled(
    records: Sequence[Record],
    subject: Subject,
    *,
    prior: InertiaPrior | str | None = "subject",
    initial: LegParameters | None = None,
    nonlinear: bool = True,
    validation_fraction: float = 0.2,
    force_noise_std_N: float = DEFAULT_FORCE_NOISE_STD_N,
    threshold: float = UNIDENTIFIABLE_REL_STD,
    max_outer: int = 4,
    tol: float = 1e-10,
    progress: ProgressFn | None = None,
) -> IdentificationResult:
    """Fit K, C, J shared by all records (each record in its own configuration).

    Parameters
    ----------
    records
        One or more :class:`~backend.identification.records.Record` (same sampling period).
    subject
        The known geometry and masses, and the inertia prior.
    prior
        ``"subject"`` (the subject's geometric inertia estimates), ``None`` (no
        prior: the data alone), or an explicit :class:`InertiaPrior`.
    initial
        Starting point; default Table 3's K and C with the prior's (or Table
        3's) inertias.
    nonlinear
        Fit the nonlinear model by defect correction (see the module docstring).
    validation_fraction
        Share of each record, at its end, held out for validation (0: none).
    force_noise_std_N
        Load-cell noise of the Kalman predictor's process-noise model.
    threshold
        Data-only relative standard error above which a parameter is flagged.
    progress
        ``progress(stage, fraction)`` callback.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    IdentificationError
        On unusable records.
    """
    records = list(records)
    _check_records(records)
    prior_obj = _resolve_prior(prior, subject)
    if initial is None:
        start = TABLE3_NOMINAL.as_vector()
        if prior_obj is not None:
            start[6:] = prior_obj.inertia_kg_m2
    else:
        start = initial.as_vector()
    family = Leg3DofFamily(subject, [r.configuration.angles_rad for r in records])
    prior_rows = None
    if prior_obj is not None:
        prior_rows = (np.arange(6, 9), np.log(np.asarray(prior_obj.inertia_kg_m2)), np.full(3, prior_obj.rel_std))
    theta, cov, params, fits, converged, iterations, notes = _fit_core(
        family,
        records,
        initial=start,
        prior_rows=prior_rows,
        nonlinear=nonlinear,
        validation_fraction=validation_fraction,
        force_noise_std_N=force_noise_std_N,
        threshold=threshold,
        max_outer=max_outer,
        progress=progress,
        model_name="leg3dof",
        tol=tol,
    )
    equivalents = _equivalents(subject, records, theta, cov)
    labels = sorted({r.configuration.label for r in records})
    return IdentificationResult(
        model="leg3dof-pooled" if len(labels) > 1 else "leg3dof",
        parameters=params,
        records=fits,
        equivalent=equivalents,
        covariance_log=cov,
        nonlinear=nonlinear,
        converged=converged,
        iterations=iterations,
        threshold=threshold,
        prior=None if prior_obj is None else {"inertia_kg_m2": list(prior_obj.inertia_kg_m2), "rel_std": prior_obj.rel_std, "source": prior_obj.source},
        notes=notes,
    )


def fit_single(record: Record, subject: Subject, **kwargs) -> IdentificationResult:
    """:func:`fit_pooled` on one record: the paper's per-configuration identification."""
    return fit_pooled([record], subject, **kwargs)


def _foot_initial(records: Sequence[Record]) -> np.ndarray:
    # Equation-error start: F = M x'' + C x' + K x on identically low-passed signals.
    rows, rhs = [], []
    for rec in records:
        fs = 1.0 / rec.period_s
        b, a = butter(4, min(10.0, 0.4 * fs) / (fs / 2))
        x = filtfilt(b, a, rec.displacement_m)
        f = filtfilt(b, a, rec.force_N)
        v = np.gradient(x, rec.period_s)
        acc = np.gradient(v, rec.period_s)
        rows.append(np.column_stack([acc, v, x]))
        rhs.append(f)
    coef = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    guess = np.array([5.0, 200.0, 1000.0])
    return np.where(coef > 0, coef, guess)


def fit_foot_model(
    records: Sequence[Record],
    *,
    validation_fraction: float = 0.2,
    force_noise_std_N: float = DEFAULT_FORCE_NOISE_STD_N,
    threshold: float = UNIDENTIFIABLE_REL_STD,
    initial: tuple[float, float, float] | None = None,
    progress: ProgressFn | None = None,
) -> IdentificationResult:
    """Eq. 1's 3-parameter foot model (M kg, C N s/m, K N/m) by the same PEM, for comparison."""
    records = list(records)
    _check_records(records)
    family = FootModelFamily(len(records))
    start = np.asarray(initial, dtype=float) if initial is not None else _foot_initial(records)
    theta, cov, params, fits, converged, iterations, notes = _fit_core(
        family,
        records,
        initial=start,
        prior_rows=None,
        nonlinear=False,
        validation_fraction=validation_fraction,
        force_noise_std_N=force_noise_std_N,
        threshold=threshold,
        max_outer=0,
        progress=progress,
        model_name="foot",
        tol=1e-10,
    )
    return IdentificationResult(
        model="foot-1dof",
        parameters=params,
        records=fits,
        equivalent=(),
        covariance_log=cov,
        nonlinear=False,
        converged=converged,
        iterations=iterations,
        threshold=threshold,
        notes=notes,
    )


def fit_foot_models_by_configuration(records: Sequence[Record], **kwargs) -> dict[str, IdentificationResult]:
    """Eq. 1 fitted per configuration (the paper's comparison): ``{label: result}``.

    One 1-DOF model cannot span several poses (its M, C, K are the leg seen
    from the foot in one pose), so records are grouped by configuration.
    ``kwargs`` go to :func:`fit_foot_model`.
    """
    groups: dict[str, list[Record]] = {}
    for record in records:
        groups.setdefault(record.configuration.label, []).append(record)
    return {label: fit_foot_model(group, **kwargs) for label, group in groups.items()}


def predict_displacement(subject: Subject, params: LegParameters, record: Record, *, nonlinear: bool = True) -> np.ndarray:
    """The model's simulated displacement for the record's measured force (open loop)."""
    if nonlinear:
        return simulate_nonlinear(subject.geometry, params, record.configuration.angles_rad, record.force_N, record.period_s)
    lin = linearize(subject.geometry, params, record.configuration.angles_rad)
    Ad, Bd = discretize_zoh(lin.A, lin.B, record.period_s)
    return _filter_output(Ad, Bd[:, 0], np.zeros(6), lin.C[0], record.force_N, np.zeros_like(record.force_N))


def fisher_information(
    subject: Subject,
    params: LegParameters,
    configuration_rad: np.ndarray,
    force_N: np.ndarray,
    period_s: float,
    noise_std_m: float,
) -> np.ndarray:
    """Expected information (9 x 9, log-parameters) of one record with this force and white output noise.

    The output-error sensitivity of the linearised model, ``Psi^T Psi / sigma^2``:
    what :func:`suggest_next_configuration` adds to the current fit's.
    """
    family = Leg3DofFamily(subject, [configuration_rad])
    theta = np.log(params.as_vector())
    thetas = np.repeat(theta[None], 10, axis=0)
    thetas[1:] += np.eye(9) * _FD_STEP
    A, B = family.continuous(thetas, 0)
    Ad, Bd = discretize_zoh(A, B, period_s)
    C = family.output_row(0)
    zeros = np.zeros_like(force_N)
    outs = np.stack([_filter_output(Ad[p], Bd[p, :, 0], np.zeros(6), C, force_N, zeros) for p in range(10)])
    psi = (outs[1:] - outs[0]).T / _FD_STEP
    return psi.T @ psi / noise_std_m**2
