"""A patient's reference contraction (MVC) and EMG amplitudes as a percentage of it.

Surface EMG amplitudes in volts depend on the electrodes, their placement and
the skin under them, so they cannot be compared between muscles, patients or
visits; divided by the amplitude of a maximal voluntary contraction (MVC) of
the same muscle they can (%MVC).

The MVC amplitude
-----------------
:func:`mvc_levels` takes the trial's EMG through the reviews' pipeline
(:func:`backend.emg.pipeline.process`, zero-phase, per contiguous stretch, as
:mod:`backend.emg.views` does) and, per muscle, finds the
:data:`MVC_WINDOW_S` = 500 ms in which the linear envelope is highest:

* ``mvc_V``: the mean envelope over that window (what envelope figures are
  divided by);
* ``mvc_rms_V``: the RMS of the filtered signal over the same window (what
  RMS figures are divided by: like with like, since the RMS of a Gaussian
  interference pattern is 1.25 times its mean rectified value).

The mean over a window rather than the single highest sample is what the EMG
literature recommends: Konrad, *The ABC of EMG* (Noraxon, 2005), ch. 6: "the
mean amplitude of the highest signal portion (e.g. 500 ms) ... not a single
peak value"; Burden, J. Electromyogr. Kinesiol. 20 (2010) 1023-1035, for
MVC normalisation in general. A single peak of the envelope would follow the
noise of the estimate; 500 ms is short enough to lie inside a 3-5 s held
contraction.

A trial without a contraction is refused: the best window must be at least
:data:`MIN_CONTRAST` times the quietest one (the rest before the contraction),
otherwise the "reference" would be noise and every %MVC meaningless.

Pure computation on arrays: no database, no recording, no HTTP.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from backend.emg.pipeline import EmgInputError

__all__ = [
    "MVC_WINDOW_S",
    "MIN_CONTRAST",
    "MvcError",
    "MvcChannel",
    "MvcLevels",
    "mvc_levels",
    "percent_of_mvc",
    "percent_fields",
]

#: Length of the window whose mean envelope is the MVC amplitude [s].
MVC_WINDOW_S = 0.5
#: The best window must be this many times the quietest one (rest) to count as a contraction.
MIN_CONTRAST = 3.0


class MvcError(EmgInputError):
    """A trial that gives no usable reference (too short, a flat channel, no contraction)."""


@dataclass(frozen=True)
class MvcChannel:
    """One muscle's reference: the best window's mean envelope and RMS [V], where and how clear."""

    name: str
    mvc_V: float
    mvc_rms_V: float
    peak_t_s: float
    rest_V: float

    @property
    def contrast(self) -> float:
        """Best window over quietest window (inf for a perfectly silent rest)."""
        return self.mvc_V / self.rest_V if self.rest_V > 0 else math.inf


@dataclass(frozen=True)
class MvcLevels:
    """The reference of every muscle of a trial."""

    channels: tuple[MvcChannel, ...]
    window_s: float

    def as_dict(self) -> dict:
        """JSON-ready: per-muscle dicts keyed by name (``mvc_V``, ``mvc_rms_V``, ``peak_t_s``, ``rest_V``, ``contrast``)."""
        def finite(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "window_s": self.window_s,
            "mvc_V": {c.name: c.mvc_V for c in self.channels},
            "mvc_rms_V": {c.name: c.mvc_rms_V for c in self.channels},
            "peak_t_s": {c.name: c.peak_t_s for c in self.channels},
            "rest_V": {c.name: c.rest_V for c in self.channels},
            "contrast": {c.name: finite(c.contrast) for c in self.channels},
        }


def _moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Mean of every ``window`` consecutive samples of a 1-D array (``len(x) - window + 1`` values)."""
    c = np.concatenate([[0.0], np.cumsum(x, dtype=float)])
    return (c[window:] - c[:-window]) / window


def mvc_levels(
    stretches: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    fs_hz: float,
    *,
    names: Sequence[str],
    window_s: float = MVC_WINDOW_S,
    min_contrast: float = MIN_CONTRAST,
) -> MvcLevels:
    """Each muscle's MVC amplitude: mean envelope and RMS of its best ``window_s``.

    Parameters
    ----------
    stretches : sequence of (t_s, filtered, envelope)
        The trial's contiguous stretches of processed EMG (filter start-up
        already left out): sample times ``(n,)`` [s], band-passed signal and
        linear envelope ``(n_channels, n)`` [V]. A window never spans two
        stretches (the samples between are missing).
    fs_hz : float
        Sampling rate.
    names : sequence of str
        One name per channel.
    window_s : float
        Window length [s].
    min_contrast : float
        Least ratio of the best window to the quietest one.

    Returns
    -------
    MvcLevels

    Raises
    ------
    MvcError
        No stretch as long as a window, a flat channel (electrode off?), or a
        channel whose best window is less than ``min_contrast`` times its
        quietest (no contraction).

    Examples
    --------
    >>> t = np.arange(3000) / 1000.0
    >>> env = np.where((t > 1.0) & (t < 2.0), 1e-3, 1e-5)[None, :]
    >>> levels = mvc_levels([(t, env, env)], 1000.0, names=["vl"])
    >>> round(levels.channels[0].mvc_V * 1e3, 6), round(levels.channels[0].contrast)
    (1.0, 100)
    """
    window = int(round(window_s * fs_hz))
    if window < 1:
        raise MvcError(f"the MVC window of {window_s:g} s holds no sample at {fs_hz:g} Hz")
    usable = [(np.asarray(t, float), np.asarray(f, float), np.asarray(e, float))
              for t, f, e in stretches if np.asarray(t).shape[0] >= window]
    if not usable:
        raise MvcError(f"the trial's EMG has no stretch of {window_s:g} s: nothing to take an MVC from")
    n_ch = usable[0][2].shape[0]
    if len(names) != n_ch:
        raise MvcError(f"{len(names)} names for {n_ch} channels")
    channels = []
    for i, name in enumerate(names):
        best = (-math.inf, 0, 0)  # mean envelope, stretch, window start
        quietest = math.inf
        for k, (_t, _f, env) in enumerate(usable):
            means = _moving_mean(env[i], window)
            j = int(np.argmax(means))
            if means[j] > best[0]:
                best = (float(means[j]), k, j)
            quietest = min(quietest, float(means.min()))
        level, k, j = best
        if not level > 0:
            raise MvcError(f"{name}: the envelope is flat (electrode off?)")
        t, filtered, _env = usable[k]
        seg = filtered[i, j:j + window]
        rest = max(quietest, 0.0)
        channel = MvcChannel(name, level, float(np.sqrt(np.mean(seg * seg))), float(t[j + window // 2]), rest)
        if channel.contrast < min_contrast:
            raise MvcError(
                f"{name}: no contraction found: the best {window_s:g} s is only {channel.contrast:.1f} times the "
                f"quietest (needs {min_contrast:g}); ask for a maximal contraction and record again"
            )
        channels.append(channel)
    return MvcLevels(tuple(channels), float(window_s))


def percent_of_mvc(value_V: float | None, mvc_V: float | None) -> float | None:
    """``100 value / mvc``; None when either is missing or the reference is not positive.

    Examples
    --------
    >>> percent_of_mvc(2e-4, 4e-4)
    50.0
    >>> percent_of_mvc(None, 4e-4) is None, percent_of_mvc(1e-4, 0.0) is None
    (True, True)
    """
    if value_V is None or mvc_V is None:
        return None
    value_V, mvc_V = float(value_V), float(mvc_V)
    if not (math.isfinite(value_V) and math.isfinite(mvc_V)) or mvc_V <= 0:
        return None
    return 100.0 * value_V / mvc_V


def percent_fields(name: str, *, rms_V, peak_envelope_V, mean_envelope_V, reference: Mapping) -> dict:
    """One muscle's figures in %MVC: RMS against the reference's RMS, envelope figures against its envelope.

    Parameters
    ----------
    name : str
        The muscle (a key of ``reference["mvc_V"]``).
    rms_V, peak_envelope_V, mean_envelope_V : float or None
        The session's figures [V].
    reference : mapping
        ``mvc_V`` and ``mvc_rms_V`` per muscle (:meth:`MvcLevels.as_dict`).

    Returns
    -------
    dict
        ``rms_pct_mvc``, ``peak_envelope_pct_mvc``, ``mean_envelope_pct_mvc``
        (None for a muscle the reference lacks).

    Examples
    --------
    >>> ref = {"mvc_V": {"vl": 4e-4}, "mvc_rms_V": {"vl": 5e-4}}
    >>> percent_fields("vl", rms_V=1e-4, peak_envelope_V=4e-4, mean_envelope_V=1e-4, reference=ref)
    {'rms_pct_mvc': 20.0, 'peak_envelope_pct_mvc': 100.0, 'mean_envelope_pct_mvc': 25.0}
    """
    mvc = (reference.get("mvc_V") or {}).get(name)
    mvc_rms = (reference.get("mvc_rms_V") or {}).get(name)
    return {
        "rms_pct_mvc": percent_of_mvc(rms_V, mvc_rms),
        "peak_envelope_pct_mvc": percent_of_mvc(peak_envelope_V, mvc),
        "mean_envelope_pct_mvc": percent_of_mvc(mean_envelope_V, mvc),
    }
