"""The rig protocol's pure parts: excitation design, the displacement guard, the next configuration.

The rig job (device node, Zenoh, storage) calls these; nothing here does I/O.

* :func:`design_excitation` picks the band of a random force from the
  sensitivity of the foot compliance to the parameters, weighted by how
  uncertain each parameter still is, and scales it to a target peak
  displacement below the safe limit (and a force cap).
* :class:`DisplacementGuard` is the per-sample abort check (no allocation);
  :func:`first_unsafe_sample` is the same on an array.
* :func:`suggest_next_configuration` predicts, for each candidate
  configuration, the posterior standard errors after one more designed record
  there, and picks the one that most reduces the worst relative standard error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from backend.identification.records import SAFE_DISPLACEMENT_LIMIT_M, Configuration, parse_configuration
from backend.identification.subject import Subject
from hardware.plants.leg3dof import PARAMETER_NAMES, LegParameters, discretize_zoh, linearize, lti_state_filter

__all__ = [
    "ProtocolError",
    "band_limited_force",
    "ExcitationDesign",
    "design_excitation",
    "DisplacementGuard",
    "first_unsafe_sample",
    "Suggestion",
    "suggest_next_configuration",
    "DEFAULT_MAX_FORCE_N",
]

#: Force cap of a designed excitation: the paper applies about 100 N (a third of
#: subject 1's weight on one leg); the rig can push 1100 N.
DEFAULT_MAX_FORCE_N = 300.0


class ProtocolError(ValueError):
    """Bad protocol input (the message says which)."""


def band_limited_force(
    n_samples: int, period_s: float, band_hz: tuple[float, float], rng: np.random.Generator, *, ramp_s: float = 0.5
) -> np.ndarray:
    """Unit-variance Gaussian noise with a flat spectrum in ``band_hz`` and nothing outside it.

    Raised-cosine ramps of ``ramp_s`` at both ends start and end the excitation at rest.

    Examples
    --------
    >>> f = band_limited_force(4000, 1e-3, (0.5, 5.0), np.random.default_rng(0))
    >>> bool(abs(float(np.std(f)) - 1.0) < 0.05 and f[0] == 0.0)
    True
    """
    lo, hi = band_hz
    nyquist = 0.5 / period_s
    if not (0 <= lo < hi <= nyquist):
        raise ProtocolError(f"band {band_hz} Hz must satisfy 0 <= low < high <= {nyquist:g} Hz")
    spectrum = np.fft.rfft(rng.normal(size=n_samples))
    freqs = np.fft.rfftfreq(n_samples, period_s)
    spectrum[(freqs < lo) | (freqs > hi)] = 0.0
    x = np.fft.irfft(spectrum, n=n_samples)
    n_ramp = min(int(round(ramp_s / period_s)), n_samples // 4)
    if n_ramp > 0:
        ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(n_ramp) / n_ramp)
        x[:n_ramp] *= ramp
        x[n_samples - n_ramp:] *= ramp[::-1]
    std = float(np.std(x))
    if std == 0.0:
        raise ProtocolError(f"band {band_hz} Hz holds no frequency of a {n_samples}-sample record")
    return x / std


def _log_compliance_sensitivity(subject: Subject, params: LegParameters, pose, freqs_hz: np.ndarray):
    # d log G(jw) / d log p_j for the foot compliance G = J0 (K + C s + M s^2)^-1 J0^T.
    def logG(p: np.ndarray) -> np.ndarray:
        lin = linearize(subject.geometry, LegParameters.from_vector(p), pose)
        w = 2 * np.pi * freqs_hz
        dyn = lin.stiffness[None] + 1j * w[:, None, None] * lin.damping[None] - (w**2)[:, None, None] * lin.mass[None]
        rhs = np.broadcast_to(lin.jacobian.astype(complex), (w.size, 3))[..., None]
        return np.log(np.einsum("i,wi->w", lin.jacobian, np.linalg.solve(dyn, rhs)[..., 0]))

    p0 = params.as_vector()
    base = logG(p0)
    sens = np.empty((9, freqs_hz.size), dtype=complex)
    for j in range(9):
        p = p0.copy()
        p[j] *= 1.0 + 1e-6
        sens[j] = (logG(p) - base) / 1e-6
    return sens, np.exp(base)


@dataclass(frozen=True)
class ExcitationDesign:
    """A designed excitation for one configuration."""

    configuration: Configuration
    force_N: np.ndarray = field(repr=False)
    period_s: float
    band_hz: tuple[float, float]
    target_peak_m: float
    predicted_peak_m: float
    peak_force_N: float
    weights: dict[str, float]

    def to_dict(self) -> dict:
        return {
            "configuration": self.configuration.label,
            "band_hz": list(self.band_hz),
            "target_peak_m": self.target_peak_m,
            "predicted_peak_m": self.predicted_peak_m,
            "peak_force_N": self.peak_force_N,
            "n_samples": int(self.force_N.size),
            "period_s": self.period_s,
            "weights": self.weights,
        }


def design_excitation(
    params: LegParameters,
    subject: Subject,
    configuration: Configuration | str,
    *,
    rel_std: Sequence[float] | None = None,
    amplitude_m: float = 0.01,
    limit_m: float = SAFE_DISPLACEMENT_LIMIT_M,
    max_force_N: float = DEFAULT_MAX_FORCE_N,
    duration_s: float = 20.0,
    sample_rate_hz: float = 1000.0,
    seed: int = 0,
    frequency_range_hz: tuple[float, float] = (0.05, 50.0),
) -> ExcitationDesign:
    """A band-limited random force for the next record, from the previous fit's sensitivity.

    With a flat force spectrum, the information a frequency carries about
    ``log p_j`` is proportional to ``|dG(jw) / d log p_j|^2`` (``G`` the foot
    compliance at ``params``).  Each parameter's curve is normalised to its
    peak and weighted by ``w_j = rel_std_j^2``, the previous fit's squared
    relative standard errors (all 1 without a previous fit); the band is where
    the weighted sum is at least a tenth of its peak: the force goes where the
    displacement says most about the parameters known worst.  The force is scaled so the
    linear model's peak displacement is ``amplitude_m`` (at most 80 % of
    ``limit_m``), then limited to ``max_force_N``.

    Raises
    ------
    ProtocolError
        If the amplitude is not below the safe limit, or a setting is not positive.

    Examples
    --------
    >>> from hardware.plants.leg3dof import TABLE3_NOMINAL
    >>> from backend.identification.subject import TABLE2_SUBJECT
    >>> d = design_excitation(TABLE3_NOMINAL, TABLE2_SUBJECT, "2", duration_s=4.0)
    >>> d.band_hz[0] < d.band_hz[1] and d.predicted_peak_m <= 0.0100001
    True
    """
    config = configuration if isinstance(configuration, Configuration) else parse_configuration(configuration)
    for name, value in (("amplitude_m", amplitude_m), ("limit_m", limit_m), ("max_force_N", max_force_N), ("duration_s", duration_s), ("sample_rate_hz", sample_rate_hz)):
        if not (math.isfinite(value) and value > 0):
            raise ProtocolError(f"{name} must be a positive number, got {value!r}")
    if amplitude_m > 0.8 * limit_m:
        raise ProtocolError(f"amplitude_m {amplitude_m:g} m must be at most 80 % of the safe limit {limit_m:g} m")
    period_s = 1.0 / sample_rate_hz
    n = int(round(duration_s * sample_rate_hz))
    hi_cap = min(frequency_range_hz[1], 0.25 * sample_rate_hz)
    freqs = np.geomspace(frequency_range_hz[0], hi_cap, 200)
    weights = np.ones(9) if rel_std is None else np.minimum(np.asarray(rel_std, dtype=float), 10.0) ** 2
    sens, G = _log_compliance_sensitivity(subject, params, config.angles_rad, freqs)
    info = np.abs(sens * G) ** 2
    score = weights @ (info / info.max(axis=1, keepdims=True))
    peak = int(np.argmax(score))
    good = score >= 0.1 * score[peak]
    lo_i, hi_i = peak, peak
    while lo_i > 0 and good[lo_i - 1]:
        lo_i -= 1
    while hi_i < freqs.size - 1 and good[hi_i + 1]:
        hi_i += 1
    band = (float(freqs[lo_i]), float(max(freqs[hi_i], 2.0 * freqs[lo_i])))
    rng = np.random.default_rng(seed)
    shape = band_limited_force(n, period_s, band, rng)
    lin = linearize(subject.geometry, params, config.angles_rad)
    Ad, Bd = discretize_zoh(lin.A, lin.B, period_s)
    d_unit = lti_state_filter(Ad, np.outer(shape, Bd[:, 0])) @ lin.C[0]
    scale = amplitude_m / float(np.max(np.abs(d_unit)))
    scale = min(scale, max_force_N / float(np.max(np.abs(shape))))
    force = shape * scale
    return ExcitationDesign(
        configuration=config,
        force_N=force,
        period_s=period_s,
        band_hz=band,
        target_peak_m=amplitude_m,
        predicted_peak_m=float(np.max(np.abs(d_unit)) * scale),
        peak_force_N=float(np.max(np.abs(force))),
        weights={name: float(w) for name, w in zip(PARAMETER_NAMES, weights)},
    )


class DisplacementGuard:
    """Per-sample abort check of the foot displacement (no allocation in :meth:`check`).

    Examples
    --------
    >>> guard = DisplacementGuard(0.02)
    >>> guard.check(0.005), guard.check(-0.025), guard.check(0.0)
    (True, False, False)
    >>> guard.trip_index, guard.trip_value_m
    (1, -0.025)
    """

    def __init__(self, limit_m: float = SAFE_DISPLACEMENT_LIMIT_M):
        if not (math.isfinite(limit_m) and limit_m > 0):
            raise ProtocolError("limit_m must be a positive number")
        self.limit_m = float(limit_m)
        self.samples = 0
        self.tripped = False
        self.trip_index: int | None = None
        self.trip_value_m: float | None = None

    def check(self, displacement_m: float) -> bool:
        """``True`` while the excitation may go on; ``False`` from the first unsafe (or non-finite) sample on."""
        index = self.samples
        self.samples += 1
        if self.tripped:
            return False
        if not (-self.limit_m <= displacement_m <= self.limit_m):  # also catches NaN
            self.tripped = True
            self.trip_index = index
            self.trip_value_m = float(displacement_m)
            return False
        return True


def first_unsafe_sample(displacement_m, limit_m: float = SAFE_DISPLACEMENT_LIMIT_M) -> int | None:
    """Index of the first sample beyond ``limit_m`` (or non-finite), or ``None``.

    Examples
    --------
    >>> first_unsafe_sample([0.0, 0.01, 0.03, 0.0], 0.02)
    2
    """
    d = np.asarray(displacement_m, dtype=float)
    bad = np.flatnonzero(~(np.abs(d) <= limit_m))
    return int(bad[0]) if bad.size else None


@dataclass(frozen=True)
class Suggestion:
    """The next configuration to record, and what each candidate was predicted to give."""

    configuration: Configuration
    predicted_worst_rel_std: float
    worst_parameter: str
    candidates: dict[str, dict]

    def to_dict(self) -> dict:
        return {
            "configuration": self.configuration.label,
            "predicted_worst_rel_std": self.predicted_worst_rel_std,
            "worst_parameter": self.worst_parameter,
            "candidates": self.candidates,
        }


def suggest_next_configuration(
    params,
    subject: Subject,
    *,
    covariance_log: np.ndarray | None = None,
    candidates: Sequence[str] = ("1", "2", "3", "4"),
    noise_std_m: float | None = None,
    amplitude_m: float = 0.01,
    duration_s: float = 20.0,
    sample_rate_hz: float = 1000.0,
    include_prior: bool = True,
    seed: int = 0,
) -> Suggestion:
    """Pick the candidate whose designed record most reduces the worst relative standard error.

    ``params`` is the current estimate (:class:`LegParameters`), or the last
    :class:`~backend.identification.result.IdentificationResult` itself (its
    values, covariance and measured noise are then used).  ``noise_std_m``
    defaults to the last fit's mean record noise, else 0.5 mm.

    The current information is the inverse of the last fit's ``covariance_log``
    (log-parameters; none before the first record, then only the subject's
    inertia prior if ``include_prior``).  For each candidate, a record is
    designed with :func:`design_excitation` and its expected information
    (:func:`~backend.identification.pem.fisher_information`, white noise of
    ``noise_std_m``) added; the predicted standard errors are the square roots of
    the diagonal of the inverse.

    Examples
    --------
    >>> from hardware.plants.leg3dof import TABLE3_NOMINAL
    >>> from backend.identification.subject import TABLE2_SUBJECT
    >>> s = suggest_next_configuration(TABLE3_NOMINAL, TABLE2_SUBJECT, duration_s=2.0)
    >>> s.configuration.label in {"1", "2", "3", "4"}
    True
    """
    from backend.identification.pem import fisher_information
    from backend.identification.result import IdentificationResult

    if isinstance(params, IdentificationResult):
        result = params
        params = result.values_as_parameters()
        if covariance_log is None:
            covariance_log = result.covariance_log
        if noise_std_m is None:
            noise_std_m = float(np.mean([r.noise_std_m for r in result.records]))
    if noise_std_m is None:
        noise_std_m = 5e-4
    if covariance_log is not None:
        current = np.linalg.pinv(np.asarray(covariance_log, dtype=float))
        rel = np.sqrt(np.abs(np.diag(covariance_log)))
    else:
        current = np.zeros((9, 9))
        if include_prior:
            current[6:, 6:] = np.eye(3) / subject.prior.rel_std**2
        rel = None
    table = {}
    best = None
    for label in candidates:
        config = parse_configuration(label)
        design = design_excitation(
            params, subject, config, rel_std=rel, amplitude_m=amplitude_m, duration_s=duration_s, sample_rate_hz=sample_rate_hz, seed=seed
        )
        info = fisher_information(subject, params, config.angles_rad, design.force_N, design.period_s, noise_std_m)
        cov = np.linalg.pinv(current + info)
        std = np.sqrt(np.abs(np.diag(cov)))
        worst = int(np.argmax(std))
        table[config.label] = {
            "predicted_rel_std": {n: float(s) for n, s in zip(PARAMETER_NAMES, std)},
            "worst_parameter": PARAMETER_NAMES[worst],
            "worst_rel_std": float(std[worst]),
            "band_hz": list(design.band_hz),
        }
        if best is None or std[worst] < best[1]:
            best = (config, float(std[worst]), PARAMETER_NAMES[worst])
    return Suggestion(best[0], best[1], best[2], table)
