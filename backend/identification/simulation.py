"""Synthetic identification records from the nonlinear leg with a known truth.

The truth is the nonlinear 3-DOF model (:func:`hardware.plants.leg3dof.simulate_nonlinear`)
driven by the *true* force; the record holds the *measured* force (plus load-cell
noise) and the measured displacement (plus white noise whose variance is, by
default, 1/20 of the displacement's: the paper's simulation check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.identification.protocol import band_limited_force
from backend.identification.records import Configuration, Record, parse_configuration, validate_record
from backend.identification.subject import TABLE2_SUBJECT, Subject
from hardware.plants.leg3dof import LegParameters, discretize_zoh, linearize, lti_state_filter, simulate_nonlinear

__all__ = ["NoiseSpec", "simulate_record", "PAPER_NOISE", "DEFAULT_BAND_HZ"]

#: Default excitation band.  The leg's slow modes sit at 0.4-1.2 Hz and its
#: fast ones (about 30 and 120 Hz) carry the inertias; with the displacement
#: capped, force above ~5 Hz moves the foot too little to rise over the paper's
#: noise, so the band stops there (see protocol.design_excitation for a band
#: chosen from a previous fit's sensitivity).
DEFAULT_BAND_HZ = (0.1, 5.0)


@dataclass(frozen=True)
class NoiseSpec:
    """Sensor noise of a synthetic record.

    ``displacement_variance_ratio``: displacement noise variance over the true
    displacement's variance (the paper: 1/20), unless ``displacement_std_m`` is
    given.  ``force_std_N``: load-cell noise on the recorded force.
    """

    displacement_variance_ratio: float = 1.0 / 20.0
    displacement_std_m: float | None = None
    force_std_N: float = 0.5


PAPER_NOISE = NoiseSpec()


def simulate_record(
    truth: LegParameters,
    configuration: Configuration | str | int,
    *,
    subject: Subject = TABLE2_SUBJECT,
    duration_s: float = 20.0,
    sample_rate_hz: float = 1000.0,
    amplitude_m: float | None = 0.01,
    force_N: np.ndarray | None = None,
    band_hz: tuple[float, float] = DEFAULT_BAND_HZ,
    noise: NoiseSpec = PAPER_NOISE,
    seed: int = 0,
    nonlinear: bool = True,
) -> Record:
    """A record of the (nonlinear) leg with parameters ``truth`` in a configuration.

    Parameters
    ----------
    truth
        The simulated patient's K, C, J.
    configuration
        1-4 (Table 1) or ``custom:th1,th2,th3``.
    amplitude_m
        Peak foot displacement the band-limited random force is scaled to
        (the paper's 1 cm); ignored when ``force_N`` is given.
    force_N
        An explicit true force (N, one value per sample) instead.
    band_hz
        Band of the random force.
    noise
        Sensor noise (:class:`NoiseSpec`).
    nonlinear
        ``False`` simulates the linearised model instead (eq. 14).

    Returns
    -------
    Record
    """
    config = configuration if isinstance(configuration, Configuration) else parse_configuration(str(configuration))
    rng = np.random.default_rng(seed)
    period_s = 1.0 / sample_rate_hz
    n = int(round(duration_s * sample_rate_hz))
    pose = config.angles_rad
    geometry = subject.geometry
    lin = linearize(geometry, truth, pose)
    Ad, Bd = discretize_zoh(lin.A, lin.B, period_s)
    if force_N is None:
        shape = band_limited_force(n, period_s, band_hz, rng)
        d_unit = lti_state_filter(Ad, np.outer(shape, Bd[:, 0])) @ lin.C[0]
        force = shape * (amplitude_m / np.max(np.abs(d_unit)))
    else:
        force = np.asarray(force_N, dtype=float)
        n = force.size
    if nonlinear:
        d_true = simulate_nonlinear(geometry, truth, pose, force, period_s)
    else:
        d_true = lti_state_filter(Ad, np.outer(force, Bd[:, 0])) @ lin.C[0]
    if noise.displacement_std_m is not None:
        d_std = noise.displacement_std_m
    else:
        d_std = float(np.sqrt(noise.displacement_variance_ratio * np.var(d_true)))
    t = np.arange(n) * period_s
    measured_d = d_true + (rng.normal(0.0, d_std, n) if d_std > 0 else 0.0)
    measured_f = force + (rng.normal(0.0, noise.force_std_N, n) if noise.force_std_N > 0 else 0.0)
    validate_record(t, measured_f, measured_d, what=f"simulated record (configuration {config.label})")
    return Record(config, t, measured_f, measured_d, source=f"simulated configuration {config.label} seed {seed}")
