"""A fixed-bin histogram of durations: O(1) to add, percentiles without sorting.

A loop that must keep its periods cannot sort a minute of samples each time a
viewer asks for the p99; a histogram of 1 us bins answers in microseconds and
never grows.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DurationHistogram"]


class DurationHistogram:
    """Absolute durations in ``resolution_s`` bins up to ``max_s`` (the last bin overflows).

    Examples
    --------
    >>> h = DurationHistogram()
    >>> for d in (0.0001, 0.0002, 0.0003, 0.0100): h.add(d)
    >>> round(h.percentile_s(50) * 1e3, 2), h.count
    (0.2, 4)
    """

    def __init__(self, resolution_s: float = 1e-6, max_s: float = 0.05):
        self.resolution_s = resolution_s
        self._bins = np.zeros(int(round(max_s / resolution_s)) + 1, dtype=np.int64)
        self._last = len(self._bins) - 1
        self.count = 0
        self.max_s = 0.0

    def add(self, duration_s: float) -> None:
        d = abs(duration_s)
        i = int(d / self.resolution_s)
        self._bins[i if i < self._last else self._last] += 1
        self.count += 1
        if d > self.max_s:
            self.max_s = d

    def percentile_s(self, q: float) -> float | None:
        """The ``q``-th percentile (0-100), to the bin's upper edge; None if empty."""
        if self.count == 0:
            return None
        rank = max(1, int(np.ceil(q / 100.0 * self.count)))
        index = int(np.searchsorted(np.cumsum(self._bins), rank))
        return (index + 1) * self.resolution_s if index < self._last else self.max_s
