"""Telemetry samples of a session, kept for the live viewers.

The control thread appends one sample per period; each viewer keeps a cursor
(the absolute index of the next sample it wants), so ten viewers cost ten
slices, not ten copies of the stream.
"""

from __future__ import annotations

from backend.session.ring import FloatRing
from hardware.protocol.frames import FrameDecodeError, TelemetryFrame, decode

__all__ = ["TelemetryBuffer"]


class TelemetryBuffer(FloatRing):
    """The last ``capacity`` samples of a session law's telemetry.

    Parameters
    ----------
    channels : tuple of str
        One name per column (the law's ``channels``).
    capacity : int
    viewer_channels : tuple of str, optional
        What the live chart draws (default: every channel); the rest is kept
        for the recording and the review.
    """

    def __init__(self, channels: tuple[str, ...], capacity: int = 20000, viewer_channels: tuple[str, ...] | None = None):
        super().__init__(capacity, len(channels))
        self.channels = tuple(channels)
        self.viewer_channels = tuple(viewer_channels or channels)
        self._viewer_index = [self.channels.index(name) for name in self.viewer_channels]

    def columns(self, rows) -> dict[str, list[float]]:
        """One list per viewer channel, what the browser charts take."""
        return {name: rows[:, i].tolist() for name, i in zip(self.viewer_channels, self._viewer_index)}

    def extend_from_frame(self, raw: bytes) -> bool:
        """Append the samples of an encoded telemetry frame (a worker's Zenoh put).

        Returns
        -------
        bool
            False, with nothing appended, if ``raw`` is not a telemetry frame
            with one column per channel of this buffer (the caller counts it).
        """
        try:
            frame = decode(raw)
        except FrameDecodeError:
            return False
        if not isinstance(frame, TelemetryFrame) or frame.samples.ndim != 2 or frame.samples.shape[1] != len(self.channels):
            return False
        self.extend(frame.samples)
        return True
