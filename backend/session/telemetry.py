"""A bounded, thread-safe buffer of telemetry samples that viewers read at their pace.

The control thread appends one sample per period; each viewer keeps a cursor
(the absolute index of the next sample it wants) so ten viewers cost ten
slices, not ten copies of the stream.
"""

from __future__ import annotations

import threading
from collections import deque

__all__ = ["TelemetryBuffer", "CHANNELS"]

CHANNELS = ("t_s", "x_d_m", "x_c_m", "x_m", "force_N", "u_c_N", "stiffness_N_per_m")


class TelemetryBuffer:
    """Keep the last ``capacity`` samples, each a tuple in :data:`CHANNELS` order."""

    def __init__(self, capacity: int = 20000):
        self._samples: deque[tuple[float, ...]] = deque(maxlen=capacity)
        self._next_index = 0  # absolute index of the next sample appended
        self._lock = threading.Lock()

    def append(self, sample: tuple[float, ...]) -> None:
        with self._lock:
            self._samples.append(sample)
            self._next_index += 1

    @property
    def total(self) -> int:
        return self._next_index

    def since(self, cursor: int, every: int = 1) -> tuple[list[tuple[float, ...]], int]:
        """Samples from absolute index ``cursor`` on, keeping one in ``every``.

        Returns the samples and the cursor to pass next time.  Samples older
        than the buffer are skipped (a slow viewer loses history, not the loop).
        """
        with self._lock:
            end = self._next_index
            start = max(cursor, end - len(self._samples))
            offset = start - (end - len(self._samples))
            picked = [self._samples[i] for i in range(offset, len(self._samples), every)]
        taken = len(picked)
        return picked, (start + taken * every) if taken else start

    def columns(self, samples: list[tuple[float, ...]]) -> dict[str, list[float]]:
        """Turn samples into one list per channel (what the browser charts take)."""
        return {name: [s[i] for s in samples] for i, name in enumerate(CHANNELS)}
