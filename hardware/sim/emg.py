"""Surface EMG generator: three quadriceps channels at 1 kHz (seed 000's MyoDAT set-up).

Channels as in the paper: 1 rectus femoris, 2 vastus medialis, 3 vastus
lateralis. Each sample is

    emg_i(t) = a_i(t) A_i c_i(t) + artefact_i(t) + hum_i(t) + noise_i(t)

* ``c_i``: unit-variance Gaussian noise shaped by a band-pass (the
  interference pattern of many motor units: most power 30-200 Hz), so the
  signal's RMS follows the activation ``a_i`` (0 rest, 1 reference
  contraction) times the channel's amplitude ``A_i`` (mV RMS at a = 1);
* motion artefacts: electrode and cable movement, low-pass (< 10 Hz)
  filtered limb acceleration, different gain per channel;
* mains hum: 50 Hz (or 60) with a third harmonic, a fixed phase per channel;
* amplifier and electrode noise, white.

The paper gives no amplitudes or units (digest 000.4); the defaults are
typical surface EMG values in mV, documented next to each field. State
(filter memories, the hum's phase, the random stream) carries over from one
block to the next, so blocks of any size make one continuous signal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = ["EmgConfig", "EmgGenerator", "CHANNELS"]

#: The paper's channel order.
CHANNELS = ("rectus_femoris", "vastus_medialis", "vastus_lateralis")


@dataclass(frozen=True)
class EmgConfig:
    """Parameters of :class:`EmgGenerator` (amplitudes in mV)."""

    fs_hz: float = 1000.0
    # RMS at the reference contraction; the vasti larger than rectus femoris
    # over the knee extension effort (typical surface values, 0.3-1 mV).
    amplitude_mV: tuple[float, float, float] = (0.35, 0.6, 0.55)
    # Shaping band of the motor-unit interference pattern.
    carrier_band_hz: tuple[float, float] = (30.0, 200.0)
    # Amplifier + skin-electrode noise, RMS (a few microvolts).
    noise_mV: float = 0.004
    mains_hz: float = 50.0
    mains_mV: tuple[float, float, float] = (0.02, 0.015, 0.025)
    mains_third_harmonic: float = 0.2
    # Motion artefact per unit knee acceleration, and its bandwidth.
    artefact_mV_per_rad_s2: tuple[float, float, float] = (0.004, 0.003, 0.005)
    artefact_cutoff_hz: float = 8.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.fs_hz > 2 * self.carrier_band_hz[1] and self.carrier_band_hz[0] > 0):
            raise ValueError("need 0 < carrier band < fs/2")
        if self.mains_hz not in (50.0, 60.0) and self.mains_hz != 0.0:
            raise ValueError("mains_hz must be 50, 60 or 0 (no hum)")


class EmgGenerator:
    """Stateful generator of raw EMG blocks, ``(3, n)`` arrays in mV.

    Examples
    --------
    >>> gen = EmgGenerator(EmgConfig(seed=1))
    >>> block = gen.generate(np.full((3, 1000), 0.5))
    >>> block.shape, gen.n_samples
    ((3, 1000), 1000)
    """

    def __init__(self, config: EmgConfig | None = None):
        self.config = c = config or EmgConfig()
        self._rng = np.random.default_rng(c.seed)
        self._sos = signal.butter(2, c.carrier_band_hz, btype="bandpass", fs=c.fs_hz, output="sos")
        # Unit output variance for unit white input: the filter's energy gain.
        impulse = np.zeros(int(4 * c.fs_hz))
        impulse[0] = 1.0
        self._carrier_gain = 1.0 / math.sqrt(float(np.sum(signal.sosfilt(self._sos, impulse) ** 2)))
        self._zi = np.zeros((self._sos.shape[0], 3, 2))
        self._sos_art = signal.butter(2, c.artefact_cutoff_hz, fs=c.fs_hz, output="sos")
        self._zi_art = np.zeros((self._sos_art.shape[0], 2))
        self._phase = self._rng.uniform(0, 2 * math.pi, 3)
        self.n_samples = 0

    def generate(self, activation, knee_acceleration_rad_s2=None) -> np.ndarray:
        """The next block of raw EMG.

        Parameters
        ----------
        activation : array_like, shape (3, n)
            Per-channel activation, 0 (rest) to 1 (reference contraction);
            values above 1 are allowed (stronger than the reference).
        knee_acceleration_rad_s2 : array_like, shape (n,), optional
            Drives the motion artefacts (none if omitted).

        Returns
        -------
        ndarray, shape (3, n), mV
        """
        c = self.config
        a = np.asarray(activation, dtype=float)
        if a.ndim != 2 or a.shape[0] != 3:
            raise ValueError(f"activation must have shape (3, n), got {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError("activation must be finite and >= 0")
        n = a.shape[1]
        # Drawn sample-major, so any split into blocks gives the same stream.
        draws = self._rng.standard_normal((n, 6)).T
        white, noise = draws[:3], draws[3:]
        carrier, self._zi = signal.sosfilt(self._sos, white, axis=1, zi=self._zi)
        out = a * (np.asarray(c.amplitude_mV)[:, None] * self._carrier_gain) * carrier
        out += c.noise_mV * noise
        if c.mains_hz:
            t = (self.n_samples + np.arange(n)) / c.fs_hz
            arg = 2 * math.pi * c.mains_hz * t[None, :] + self._phase[:, None]
            out += np.asarray(c.mains_mV)[:, None] * (np.sin(arg) + c.mains_third_harmonic * np.sin(3 * arg))
        if knee_acceleration_rad_s2 is not None:
            acc = np.asarray(knee_acceleration_rad_s2, dtype=float)
            if acc.shape != (n,):
                raise ValueError(f"knee acceleration must have shape ({n},), got {acc.shape}")
            low, self._zi_art = signal.sosfilt(self._sos_art, acc, zi=self._zi_art)
            out += np.asarray(c.artefact_mV_per_rad_s2)[:, None] * low[None, :]
        self.n_samples += n
        return out
