"""Telemetry samples of a session, kept for the live viewers.

The control thread appends one sample per period; each viewer keeps a cursor
(the absolute index of the next sample it wants), so ten viewers cost ten
slices, not ten copies of the stream.
"""

from __future__ import annotations

from backend.session.ring import FloatRing

__all__ = ["TelemetryBuffer", "CHANNELS"]

CHANNELS = ("t_s", "x_d_m", "x_c_m", "x_m", "force_N", "u_c_N", "stiffness_N_per_m")
# What the live chart draws; the rest is kept for review and recordings.
VIEWER_CHANNELS = ("t_s", "x_d_m", "x_c_m", "x_m", "force_N")


class TelemetryBuffer(FloatRing):
    """The last ``capacity`` samples, one column per name in :data:`CHANNELS`."""

    def __init__(self, capacity: int = 20000):
        super().__init__(capacity, len(CHANNELS))

    def columns(self, rows) -> dict[str, list[float]]:
        """One list per viewer channel, what the browser charts take."""
        return {name: rows[:, CHANNELS.index(name)].tolist() for name in VIEWER_CHANNELS}
