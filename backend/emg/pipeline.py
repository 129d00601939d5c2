"""Surface EMG pipeline: band-pass, notch, rectification, envelope, moving RMS, normalisation.

Per channel, in order (the classic linear-envelope chain; seed 000 gives only
"2nd- and 4th-order high-pass" pre-filters without cut-offs, digest 000.1):

1. band-pass 20-450 Hz (Butterworth, ``band_order`` per edge), removing
   motion artefacts and baseline drift below and noise above;
2. optional notch at the mains frequency (50 or 60 Hz, quality ``notch_q``);
3. full-wave rectification;
4. linear envelope: low-pass at 6 Hz (Butterworth, ``envelope_order``);
5. moving RMS over ``rms_window_s`` of the filtered signal (not rectified);
6. normalisation of the envelope to a per-patient reference contraction
   (:func:`reference_levels`), so 1.0 means "as active as in the reference".

:func:`process` works on a whole recording; :class:`EmgStream` on blocks as
they arrive (e.g. 3 x 1 kHz from the device), carrying filter states and the
RMS window across blocks. Both use the same causal filters, so the stream's
output equals the batch output sample for sample; ``process(...,
zero_phase=True)`` runs the filters forward and backward for offline review
(no lag, not available live).

Bad input raises :class:`EmgInputError` (a ``ValueError``) naming what is
wrong; a stream with gaps raises :class:`EmgGapError` (or, with
``on_gap="reset"``, restarts its filters and counts the gap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = [
    "EmgInputError",
    "EmgGapError",
    "EmgPipelineConfig",
    "EmgProcessed",
    "process",
    "reference_levels",
    "check_timestamps",
    "EmgStream",
    "StreamBlock",
]


class EmgInputError(ValueError):
    """EMG data that cannot be processed (shape, NaN, rate, settings)."""


class EmgGapError(EmgInputError):
    """Samples are missing from an EMG stream or recording."""


@dataclass(frozen=True)
class EmgPipelineConfig:
    """Settings of the pipeline (defaults: the issue's 20-450 Hz, 6 Hz envelope)."""

    fs_hz: float = 1000.0
    band_hz: tuple[float, float] = (20.0, 450.0)
    band_order: int = 4
    notch_hz: float | None = 50.0
    notch_q: float = 30.0
    envelope_hz: float = 6.0
    envelope_order: int = 2
    rms_window_s: float = 0.1

    def __post_init__(self) -> None:
        lo, hi = self.band_hz
        if not (math.isfinite(self.fs_hz) and self.fs_hz > 0):
            raise EmgInputError(f"sampling rate must be positive, got {self.fs_hz!r}")
        if not (0 < lo < hi < self.fs_hz / 2):
            raise EmgInputError(f"band {self.band_hz} Hz must satisfy 0 < low < high < fs/2 = {self.fs_hz / 2:g} Hz")
        if self.notch_hz is not None and self.notch_hz not in (50.0, 60.0):
            raise EmgInputError(f"notch must be 50 or 60 Hz (or None), got {self.notch_hz!r}")
        if not (0 < self.envelope_hz < self.fs_hz / 2):
            raise EmgInputError("envelope cut-off must be in (0, fs/2)")
        if self.rms_window_s * self.fs_hz < 1:
            raise EmgInputError("the RMS window must hold at least one sample")

    @property
    def rms_window_samples(self) -> int:
        return int(round(self.rms_window_s * self.fs_hz))

    def filters(self) -> tuple[np.ndarray, np.ndarray]:
        """``(pre, envelope)`` second-order sections: band-pass (+ notch), and the envelope low-pass."""
        pre = signal.butter(self.band_order, self.band_hz, btype="bandpass", fs=self.fs_hz, output="sos")
        if self.notch_hz is not None:
            b, a = signal.iirnotch(self.notch_hz, self.notch_q, fs=self.fs_hz)
            pre = np.vstack([pre, signal.tf2sos(b, a)])
        env = signal.butter(self.envelope_order, self.envelope_hz, fs=self.fs_hz, output="sos")
        return pre, env


@dataclass(frozen=True)
class EmgProcessed:
    """Outputs of :func:`process`, each ``(n_channels, n)``."""

    filtered: np.ndarray
    envelope: np.ndarray
    rms: np.ndarray
    envelope_normalised: np.ndarray | None
    fs_hz: float


def _as_channels(raw, name: str = "EMG") -> np.ndarray:
    x = np.asarray(raw, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2:
        raise EmgInputError(f"{name} must be (channels, samples), got shape {x.shape}")
    bad = ~np.isfinite(x)
    if bad.any():
        ch, idx = np.nonzero(bad)
        raise EmgGapError(
            f"{name} has {int(bad.sum())} non-finite samples (first: channel {int(ch[0])}, sample {int(idx[0])}); "
            "dropped samples must not be filled with NaN: split the recording at the gap"
        )
    return x


def _moving_rms(x: np.ndarray, window: int, carry: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Causal moving RMS; ``carry`` holds the previous ``window - 1`` squared samples (zeros at start)."""
    sq = x * x
    if carry is None:
        carry = np.zeros((x.shape[0], window - 1))
    ext = np.concatenate([carry, sq], axis=1)
    c = np.concatenate([np.zeros((x.shape[0], 1)), np.cumsum(ext, axis=1)], axis=1)
    sums = c[:, window:] - c[:, :-window]
    rms = np.sqrt(np.maximum(sums, 0.0) / window)
    return rms, ext[:, ext.shape[1] - (window - 1):] if window > 1 else np.zeros((x.shape[0], 0))


def process(raw, config: EmgPipelineConfig | None = None, reference=None, *, zero_phase: bool = False) -> EmgProcessed:
    """Run the whole pipeline on a recording.

    Parameters
    ----------
    raw : array_like, shape (n_channels, n) or (n,)
        Raw EMG (any unit; the outputs keep it).
    config : EmgPipelineConfig, optional
    reference : array_like, shape (n_channels,), optional
        Envelope level of each channel's reference contraction
        (:func:`reference_levels`); if given, ``envelope_normalised`` is
        ``envelope / reference``.
    zero_phase : bool
        Filter forward and backward (offline only).

    Returns
    -------
    EmgProcessed

    Raises
    ------
    EmgInputError, EmgGapError

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> out = process(rng.standard_normal((3, 2000)))
    >>> out.envelope.shape
    (3, 2000)
    """
    c = config or EmgPipelineConfig()
    x = _as_channels(raw)
    pre, env = c.filters()
    if zero_phase:
        if x.shape[1] <= 3 * (2 * pre.shape[0] + 1):
            raise EmgInputError("recording too short for zero-phase filtering")
        filtered = signal.sosfiltfilt(pre, x, axis=1)
        envelope = signal.sosfiltfilt(env, np.abs(filtered), axis=1)
    else:
        filtered = signal.sosfilt(pre, x, axis=1)
        envelope = signal.sosfilt(env, np.abs(filtered), axis=1)
    rms, _ = _moving_rms(filtered, c.rms_window_samples)
    return EmgProcessed(filtered, envelope, rms, _normalise(envelope, reference), c.fs_hz)


def _normalise(envelope: np.ndarray, reference) -> np.ndarray | None:
    if reference is None:
        return None
    ref = np.asarray(reference, dtype=float).reshape(-1)
    if ref.shape[0] != envelope.shape[0]:
        raise EmgInputError(f"need one reference level per channel ({envelope.shape[0]}), got {ref.shape[0]}")
    if not np.all(np.isfinite(ref) & (ref > 0)):
        raise EmgInputError(f"reference levels must be positive, got {ref.tolist()}")
    return envelope / ref[:, None]


def reference_levels(raw_reference, config: EmgPipelineConfig | None = None, *, settle_s: float = 0.5) -> np.ndarray:
    """Per-channel envelope level of a reference contraction (e.g. a maximal voluntary one).

    The mean envelope after the filters have settled (the first ``settle_s``
    is skipped), so a held contraction gives its steady level.

    Raises
    ------
    EmgInputError
        If the recording is shorter than ``settle_s`` + 0.5 s or a channel is flat.
    """
    c = config or EmgPipelineConfig()
    x = _as_channels(raw_reference, "reference contraction")
    skip = int(settle_s * c.fs_hz)
    if x.shape[1] < skip + int(0.5 * c.fs_hz):
        raise EmgInputError(f"reference contraction too short: need at least {settle_s + 0.5:g} s")
    level = process(x, c).envelope[:, skip:].mean(axis=1)
    if np.any(level <= 0):
        raise EmgInputError("a reference channel is flat (electrode off?)")
    return level


def check_timestamps(t_s, fs_hz: float, *, tolerance: float = 0.5) -> None:
    """Raise :class:`EmgGapError` if sample times are not contiguous at ``fs_hz``.

    Examples
    --------
    >>> check_timestamps(np.arange(10) / 1000.0, 1000.0)
    >>> check_timestamps(np.r_[np.arange(5), np.arange(8, 12)] / 1000.0, 1000.0)
    Traceback (most recent call last):
    ...
    backend.emg.pipeline.EmgGapError: EMG gap at t = 0.004 s: 3 samples missing (3 ms)
    """
    t = np.asarray(t_s, dtype=float)
    steps = np.diff(t) * fs_hz
    bad = np.flatnonzero(np.abs(steps - 1.0) > tolerance)
    if bad.size:
        i = int(bad[0])
        missing = int(round(steps[i])) - 1
        if missing < 0:
            raise EmgGapError(f"EMG samples out of order at t = {t[i]:g} s")
        raise EmgGapError(
            f"EMG gap at t = {t[i]:g} s: {missing} samples missing ({missing * 1e3 / fs_hz:g} ms)"
        )


@dataclass(frozen=True)
class StreamBlock:
    """Outputs for one pushed block, each ``(n_channels, n)``."""

    first_index: int
    filtered: np.ndarray
    envelope: np.ndarray
    rms: np.ndarray
    envelope_normalised: np.ndarray | None
    gap_before: int


class EmgStream:
    """The pipeline on consecutive blocks (live use).

    Parameters
    ----------
    config : EmgPipelineConfig, optional
    n_channels : int
    reference : array_like, optional
        Reference levels for normalisation.
    on_gap : {"raise", "reset"}
        What a missing stretch does: raise :class:`EmgGapError`, or restart
        the filters at the new block (counted in ``gaps``, reported by
        ``StreamBlock.gap_before``).

    Examples
    --------
    >>> s = EmgStream(n_channels=3)
    >>> b = s.push(np.zeros((3, 100)), first_index=0)
    >>> s.push(np.zeros((3, 100)), first_index=150)
    Traceback (most recent call last):
    ...
    backend.emg.pipeline.EmgGapError: EMG stream gap before sample 150: expected sample 100, 50 samples (50 ms) missing
    """

    def __init__(self, config: EmgPipelineConfig | None = None, n_channels: int = 3, reference=None, on_gap: str = "raise"):
        if on_gap not in ("raise", "reset"):
            raise EmgInputError(f"on_gap must be 'raise' or 'reset', got {on_gap!r}")
        self.config = config or EmgPipelineConfig()
        self.n_channels = n_channels
        self.reference = None if reference is None else np.asarray(reference, dtype=float)
        self.on_gap = on_gap
        self._pre, self._env = self.config.filters()
        self.gaps = 0
        self.reset()

    def reset(self, next_index: int = 0) -> None:
        """Restart the filters (zero state) expecting ``next_index`` next."""
        n = self.n_channels
        self._zi_pre = np.zeros((self._pre.shape[0], n, 2))
        self._zi_env = np.zeros((self._env.shape[0], n, 2))
        self._carry = None
        self.next_index = next_index

    def push(self, block, first_index: int | None = None) -> StreamBlock:
        """Process the next block ``(n_channels, n)``; ``first_index`` is its first sample's index.

        Raises
        ------
        EmgGapError
            Samples missing before this block (``on_gap="raise"``), a repeated
            or out-of-order block, or non-finite samples.
        EmgInputError
            Wrong number of channels.
        """
        x = _as_channels(block, "EMG block")
        if x.shape[0] != self.n_channels:
            raise EmgInputError(f"EMG block has {x.shape[0]} channels, the stream has {self.n_channels}")
        gap = 0
        if first_index is not None and first_index != self.next_index:
            if first_index < self.next_index:
                raise EmgGapError(
                    f"EMG block starting at sample {first_index} overlaps or repeats (expected {self.next_index})"
                )
            gap = first_index - self.next_index
            if self.on_gap == "raise":
                ms = gap * 1e3 / self.config.fs_hz
                raise EmgGapError(
                    f"EMG stream gap before sample {first_index}: expected sample {self.next_index}, "
                    f"{gap} samples ({ms:g} ms) missing"
                )
            self.gaps += 1
            self.reset(first_index)
        start = self.next_index
        filtered, self._zi_pre = signal.sosfilt(self._pre, x, axis=1, zi=self._zi_pre)
        envelope, self._zi_env = signal.sosfilt(self._env, np.abs(filtered), axis=1, zi=self._zi_env)
        rms, self._carry = _moving_rms(filtered, self.config.rms_window_samples, self._carry)
        self.next_index = start + x.shape[1]
        return StreamBlock(start, filtered, envelope, rms, _normalise(envelope, self.reference), gap)
