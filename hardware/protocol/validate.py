"""Receiver-side checks of a frame stream, with counters of every reject.

A receiver keeps one :class:`FrameValidator` per stream (one publisher's frames
of one type).  A frame is rejected, and counted, when it cannot be decoded, has
a NaN or infinite value, has a value outside its channel's range, is older than
``max_age_s`` (or implausibly far in the future), or repeats or precedes a
sequence number already seen.

A sequence *gap* (frames lost in between) is counted, by the number of frames
missing, but the frame after the gap is accepted: it is the newest valid
information, and rejecting it would turn one lost frame into two.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from .frames import CommandFrame, FrameDecodeError, StateFrame, decode
from .schemas import FrameSchema

__all__ = ["RejectCounters", "FrameValidator"]

_SEQ_MOD = 1 << 32


@dataclass(slots=True)
class RejectCounters:
    """How many frames were accepted and why the others were rejected."""

    accepted: int = 0
    decode: int = 0
    nan: int = 0
    range: int = 0
    stale: int = 0
    reordered: int = 0
    gap: int = 0  # frames missing between accepted ones (not a reject of the frame)

    def as_dict(self) -> dict[str, int]:
        return {
            "accepted": self.accepted,
            "decode": self.decode,
            "nan": self.nan,
            "range": self.range,
            "stale": self.stale,
            "reordered": self.reordered,
            "gap": self.gap,
        }

    @property
    def rejected(self) -> int:
        return self.decode + self.nan + self.range + self.stale + self.reordered


@dataclass
class FrameValidator:
    """Validate and count one stream of state or command frames.

    Parameters
    ----------
    schema : FrameSchema
        Channel names and accepted ranges.
    expected_type : type
        ``StateFrame`` or ``CommandFrame``.
    max_age_s : float
        Frames older than this, by the receiver's wall clock, are stale.
    clock_ns : callable
        Wall clock in ns; injectable for tests.

    Examples
    --------
    >>> from hardware.protocol.schemas import PNEUMATIC_COMMAND
    >>> from hardware.protocol.frames import encode
    >>> v = FrameValidator(PNEUMATIC_COMMAND, CommandFrame, max_age_s=1.0)
    >>> f = CommandFrame(1, time.time_ns(), 7, 0, 0, (float("nan"), 0.0))
    >>> v.accept(encode(f)) is None, v.counters.nan
    (True, 1)
    """

    schema: FrameSchema
    expected_type: type
    max_age_s: float
    clock_ns: Callable[[], int] = time.time_ns
    counters: RejectCounters = field(default_factory=RejectCounters)
    last_seq: int | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def reset_sequence(self) -> None:
        """Forget the last sequence number (a new publisher took over the stream)."""
        with self._lock:
            self.last_seq = None

    def accept(self, payload: bytes) -> StateFrame | CommandFrame | None:
        """Return the decoded frame if it passes every check, else ``None``."""
        with self._lock:
            return self._accept(payload)

    def _accept(self, payload: bytes):
        c = self.counters
        try:
            frame = decode(payload)
        except FrameDecodeError:
            c.decode += 1
            return None
        if not isinstance(frame, self.expected_type) or len(frame.values) != len(
            self.schema.channels
        ):
            c.decode += 1
            return None
        for value, spec in zip(frame.values, self.schema.channels):
            if not math.isfinite(value):
                c.nan += 1
                return None
            if value < spec.minimum or value > spec.maximum:
                c.range += 1
                return None
        age_s = (self.clock_ns() - frame.t_ns) * 1e-9
        if age_s > self.max_age_s or age_s < -self.max_age_s:
            c.stale += 1
            return None
        if self.last_seq is not None:
            step = (frame.seq - self.last_seq) % _SEQ_MOD
            if step == 0 or step > _SEQ_MOD // 2:
                c.reordered += 1
                return None
            c.gap += step - 1
        self.last_seq = frame.seq
        c.accepted += 1
        return frame
