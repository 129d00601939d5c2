"""A fixed-size ring of float rows in one numpy array.

The control loop appends a row per period.  Keeping rows in a preallocated
array (not a deque of Python tuples) means no garbage for the collector, whose
full passes over millions of small objects cost a 1 kHz loop its deadlines.
"""

from __future__ import annotations

import threading

import numpy as np

__all__ = ["FloatRing"]


class FloatRing:
    """The last ``capacity`` rows of ``width`` floats, with absolute row indices.

    Examples
    --------
    >>> r = FloatRing(capacity=3, width=1)
    >>> for v in range(5): r.append((float(v),))
    >>> r.since(0)[0][:, 0].tolist(), r.total
    ([2.0, 3.0, 4.0], 5)
    """

    def __init__(self, capacity: int, width: int):
        self._data = np.zeros((capacity, width))
        self.capacity = capacity
        self.total = 0  # rows ever appended; the next row's absolute index
        self._lock = threading.Lock()

    def append(self, row) -> None:
        with self._lock:
            self._data[self.total % self.capacity] = row
            self.total += 1

    def extend(self, rows: np.ndarray) -> None:
        """Append many rows at once (a received batch)."""
        rows = rows[-self.capacity :]
        with self._lock:
            index = (self.total + np.arange(len(rows))) % self.capacity
            self._data[index] = rows
            self.total += len(rows)

    def since(self, cursor: int, every: int = 1) -> tuple[np.ndarray, int]:
        """Rows from absolute index ``cursor`` on (one in ``every``) and the next cursor.

        Rows already overwritten are skipped: a slow reader loses history, the
        writer never waits.
        """
        with self._lock:
            end = self.total
            start = max(cursor, end - self.capacity)
            indices = np.arange(start, end, every)
            rows = self._data[indices % self.capacity]
        next_cursor = int(indices[-1]) + every if len(indices) else start
        return rows, next_cursor

    def column(self, index: int) -> np.ndarray:
        """One column of every row still held, oldest first."""
        rows, _ = self.since(0)
        return rows[:, index]
