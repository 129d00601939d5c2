"""Per-session EMG summaries and the assisted-versus-unassisted comparison (seed 000, Table 3).

:func:`session_summary` gives per channel the peak and mean of the envelope,
the RMS of the filtered signal and its extremes (the quantities of the
paper's Table 3, maximum and minimum amplitude). :func:`compare_sessions`
puts an unassisted and an assisted session side by side with the relative
reduction of each quantity (positive: less muscle activity with help).

:data:`PAPER_TABLE3` holds Table 3 as extracted (garbled in print; the
digest's reading: rows are channels 1-3, columns (unassisted, assisted) for
one extreme, then for the other; units not given). :func:`paper_table3_reductions`
computes the reductions from those numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.emg.pipeline import EmgPipelineConfig, EmgProcessed, EmgInputError, process

__all__ = [
    "CHANNEL_NAMES",
    "ChannelSummary",
    "SessionSummary",
    "ChannelComparison",
    "session_summary",
    "compare_sessions",
    "PAPER_TABLE3",
    "paper_table3_reductions",
]

#: Seed 000's channel order.
CHANNEL_NAMES = ("rectus_femoris", "vastus_medialis", "vastus_lateralis")

#: Table 3 as extracted: per channel (unassisted, assisted, unassisted, assisted).
PAPER_TABLE3 = {
    "rectus_femoris": (-501.0, -343.0, -423.6, -390.0),
    "vastus_medialis": (-0.9717, -0.5469, -0.8399, -0.6641),
    "vastus_lateralis": (-242.9, -136.7, -208.7, -166.0),
}


@dataclass(frozen=True)
class ChannelSummary:
    """One channel of one session (units of the raw signal; envelope normalised if a reference was given)."""

    name: str
    peak_envelope: float
    mean_envelope: float
    rms: float
    max_amplitude: float
    min_amplitude: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class SessionSummary:
    channels: tuple[ChannelSummary, ...]
    duration_s: float
    normalised: bool

    def as_dict(self) -> dict:
        return {"channels": [c.as_dict() for c in self.channels], "duration_s": self.duration_s, "normalised": self.normalised}


def session_summary(
    raw_or_processed, config: EmgPipelineConfig | None = None, reference=None, *, names=CHANNEL_NAMES, skip_s: float = 0.5
) -> SessionSummary:
    """Peak, mean envelope, RMS and extremes per channel of a session.

    Parameters
    ----------
    raw_or_processed : array_like (channels, n) or EmgProcessed
        Raw EMG (processed here, causal filters) or the output of :func:`process`.
    config : EmgPipelineConfig, optional
    reference : array_like, optional
        Reference levels: the envelope figures are then normalised.
    names : sequence of str
    skip_s : float
        Leading time left out (filter start-up).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> s = session_summary(rng.standard_normal((3, 3000)))
    >>> [c.name for c in s.channels]
    ['rectus_femoris', 'vastus_medialis', 'vastus_lateralis']
    """
    c = config or EmgPipelineConfig()
    out = raw_or_processed if isinstance(raw_or_processed, EmgProcessed) else process(raw_or_processed, c, reference)
    skip = int(skip_s * out.fs_hz)
    n = out.filtered.shape[1]
    if n <= skip:
        raise EmgInputError(f"session shorter than the {skip_s:g} s start-up that is left out")
    env = out.envelope_normalised if out.envelope_normalised is not None else out.envelope
    if len(names) != out.filtered.shape[0]:
        names = tuple(f"ch{i + 1}" for i in range(out.filtered.shape[0]))
    chans = []
    for i, name in enumerate(names):
        f = out.filtered[i, skip:]
        e = env[i, skip:]
        chans.append(ChannelSummary(name, float(e.max()), float(e.mean()), float(np.sqrt(np.mean(f * f))), float(f.max()), float(f.min())))
    return SessionSummary(tuple(chans), n / out.fs_hz, out.envelope_normalised is not None)


@dataclass(frozen=True)
class ChannelComparison:
    """Unassisted versus assisted figures of one channel; reductions in percent."""

    name: str
    unassisted: ChannelSummary
    assisted: ChannelSummary

    @staticmethod
    def _reduction(u: float, a: float) -> float:
        return 100.0 * (abs(u) - abs(a)) / abs(u) if u != 0 else 0.0

    @property
    def rms_reduction_pct(self) -> float:
        return self._reduction(self.unassisted.rms, self.assisted.rms)

    @property
    def peak_envelope_reduction_pct(self) -> float:
        return self._reduction(self.unassisted.peak_envelope, self.assisted.peak_envelope)

    @property
    def mean_envelope_reduction_pct(self) -> float:
        return self._reduction(self.unassisted.mean_envelope, self.assisted.mean_envelope)

    def as_row(self) -> dict:
        u, a = self.unassisted, self.assisted
        return {
            "channel": self.name,
            "unassisted_max": u.max_amplitude, "assisted_max": a.max_amplitude,
            "unassisted_min": u.min_amplitude, "assisted_min": a.min_amplitude,
            "unassisted_rms": u.rms, "assisted_rms": a.rms, "rms_reduction_pct": self.rms_reduction_pct,
            "unassisted_peak_envelope": u.peak_envelope, "assisted_peak_envelope": a.peak_envelope,
            "peak_envelope_reduction_pct": self.peak_envelope_reduction_pct,
            "unassisted_mean_envelope": u.mean_envelope, "assisted_mean_envelope": a.mean_envelope,
            "mean_envelope_reduction_pct": self.mean_envelope_reduction_pct,
        }


def compare_sessions(unassisted: SessionSummary, assisted: SessionSummary) -> list[ChannelComparison]:
    """Table 3's comparison for two sessions of the same patient (same channels).

    Raises
    ------
    EmgInputError
        If the channels differ or only one session is normalised.
    """
    if [c.name for c in unassisted.channels] != [c.name for c in assisted.channels]:
        raise EmgInputError("the two sessions have different channels")
    if unassisted.normalised != assisted.normalised:
        raise EmgInputError("compare normalised with normalised (same reference) or raw with raw")
    return [ChannelComparison(u.name, u, a) for u, a in zip(unassisted.channels, assisted.channels)]


def paper_table3_reductions() -> dict[str, tuple[float, float]]:
    """Relative reductions (percent) of both extremes per channel, from :data:`PAPER_TABLE3`.

    Examples
    --------
    >>> {k: tuple(round(v, 1) for v in r) for k, r in paper_table3_reductions().items()}
    {'rectus_femoris': (31.5, 7.9), 'vastus_medialis': (43.7, 20.9), 'vastus_lateralis': (43.7, 20.5)}
    """
    out = {}
    for name, (u1, a1, u2, a2) in PAPER_TABLE3.items():
        out[name] = (ChannelComparison._reduction(u1, a1), ChannelComparison._reduction(u2, a2))
    return out
