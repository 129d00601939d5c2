"""Live EMG of a knee-exoskeleton session for the browser (seed 000, issue 6).

While a ``knee_exo`` session runs, the web process subscribes to the device's
EMG frames (``rehab/<site>/devices/<id>/emg``: blocks of 3 channels at 1 kHz,
volts), runs them through :class:`backend.emg.pipeline.EmgStream` (band-pass
20-450 Hz, 50 Hz notch, full-wave rectification, 6 Hz linear envelope) and
keeps the last ``window_s`` of

* the raw signal, decimated for display by keeping the sample of largest
  magnitude in each bucket of ``raw_decimation`` (so peaks and the visible
  amplitude survive, unlike plain down-sampling; 8 gives 125 samples a
  second, about one per pixel of a 10 s chart: drawing more cost the
  browser half a core), and
* the envelope, down-sampled by ``envelope_decimation`` (it holds nothing
  above 6 Hz; by default at the raw signal's display rate, so both share
  one time axis and a chart draws them together).

Viewers read both rings with cursors (:meth:`EmgRelay.message_since`), as
they read the session's telemetry. Time ``t_s`` is the sample index over the
sampling rate, counted from the first block the relay received (missing
samples advance it, so a gap shows on the time axis).

Gaps: the device numbers its EMG blocks; a jump in the sequence is a gap of
that many blocks (sized like the last one). The stream then restarts its
filters (``on_gap="reset"``), and the gap is counted and shown. Frames that
do not decode, have another rate or channel count, or contain non-finite
samples are rejected and counted; nothing here raises into Zenoh's thread.

The processing is :mod:`backend.emg.pipeline`'s; this module only does the
I/O around it (:meth:`EmgRelay.ingest` takes the frame bytes, so it is tested
without Zenoh).
"""

from __future__ import annotations

import logging
import threading

import numpy as np

from backend.emg.pipeline import EmgInputError, EmgPipelineConfig, EmgStream
from backend.emg.summary import CHANNEL_NAMES
from backend.session.ring import FloatRing
from hardware.protocol.frames import EmgFrame, FrameDecodeError, decode

__all__ = ["EmgRelay"]

log = logging.getLogger(__name__)

_SEQ_MOD = 1 << 32


def _peak_pick(x: np.ndarray, k: int) -> np.ndarray:
    """``(n_ch, m*k)`` to ``(n_ch, m)``: in each bucket of ``k``, the sample of largest magnitude.

    Examples
    --------
    >>> _peak_pick(np.array([[1.0, -3.0, 2.0, 0.5]]), 2).tolist()
    [[-3.0, 2.0]]
    """
    b = x.reshape(x.shape[0], -1, k)
    idx = np.abs(b).argmax(axis=2)
    return np.take_along_axis(b, idx[..., None], axis=2)[..., 0]


class EmgRelay:
    """Live EMG of one device: the pipeline, display rings and gap counters.

    Parameters
    ----------
    channels : sequence of str
        Channel names in frame order (default seed 000's three muscles).
    fs_hz : float
        The device's EMG rate; frames at another rate are rejected.
    window_s : float
        How much the rings hold (what a new viewer gets first).
    raw_decimation, envelope_decimation : int
        Display decimation of the raw signal and of the envelope.
    config : EmgPipelineConfig, optional
        Pipeline settings (default: 20-450 Hz, 50 Hz notch, 6 Hz envelope).

    Examples
    --------
    >>> from hardware.protocol.frames import encode
    >>> relay = EmgRelay()
    >>> for seq in (1, 2, 4):  # block 3 is lost
    ...     relay.ingest(encode(EmgFrame(seq, 0, 1000.0, np.zeros((3, 20)))))
    >>> relay.frames, relay.gaps, relay.missing_samples
    (3, 1, 20)
    """

    #: Blocks the ring channel holds between two polls (1.3 s at 20 ms blocks).
    RING_BLOCKS = 64
    #: Poll interval of the relay's thread: half an EMG block.
    POLL_S = 0.01

    def __init__(
        self,
        channels=CHANNEL_NAMES,
        *,
        fs_hz: float = 1000.0,
        window_s: float = 10.0,
        raw_decimation: int = 8,
        envelope_decimation: int = 8,
        config: EmgPipelineConfig | None = None,
    ):
        if raw_decimation < 1 or envelope_decimation < 1:
            raise ValueError("decimation factors must be at least 1")
        self.channels = tuple(channels)
        self.fs_hz = float(fs_hz)
        self.raw_decimation = int(raw_decimation)
        self.envelope_decimation = int(envelope_decimation)
        self.config = config or EmgPipelineConfig(fs_hz=self.fs_hz)
        n = len(self.channels)
        self.stream = EmgStream(self.config, n_channels=n, on_gap="reset")
        self.raw = FloatRing(max(16, int(window_s * fs_hz / raw_decimation)), 1 + n)
        self.envelope = FloatRing(max(16, int(window_s * fs_hz / envelope_decimation)), 1 + n)
        self.frames = 0
        self.gaps = 0
        self.missing_samples = 0
        self.rejected = 0
        self._next_seq: int | None = None
        self._next_index = 0
        self._last_block_n = 0
        self._carry_raw = np.zeros((n, 0))
        self._carry_env = np.zeros((n, 0))
        self._lock = threading.Lock()
        self._subscriber = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()

    # -- I/O ----------------------------------------------------------------------
    def start(self, zenoh_session, key: str) -> None:
        """Subscribe to the device's EMG key on ``zenoh_session`` and process in a thread of its own.

        Not in a Zenoh callback: the web process is the Zenoh router, and a
        callback waiting for the GIL (busy with JSON and HTTP) holds up the
        Zenoh thread that also routes the session's state and command frames;
        at a 30 ms device watchdog that stalls sessions. A ring channel keeps
        Zenoh's threads free (the last ``RING_BLOCKS`` blocks wait there).
        """
        import zenoh

        self._subscriber = zenoh_session.declare_subscriber(key, zenoh.handlers.RingChannel(self.RING_BLOCKS))
        self._stopping.clear()
        self._thread = threading.Thread(target=self._pump, name="emg-relay", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        sub = self._subscriber
        while sub is not None and not self._stopping.is_set():
            try:
                sample = sub.try_recv()
            except Exception:  # undeclared (stopped) or the session closed
                return
            if sample is None:
                self._stopping.wait(self.POLL_S)
                continue
            self.ingest(sample.payload.to_bytes())

    def stop(self) -> None:
        """Stop listening (the rings stay readable)."""
        self._stopping.set()
        sub, self._subscriber = self._subscriber, None
        if sub is not None:
            try:
                sub.undeclare()
            except Exception:  # the Zenoh session may already be closed at shutdown
                pass
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    # -- processing -----------------------------------------------------------------
    def ingest(self, payload: bytes) -> None:
        """Take one EMG frame as received; bad frames are counted, never raised."""
        try:
            frame = decode(payload)
        except FrameDecodeError:
            self.rejected += 1
            return
        if not isinstance(frame, EmgFrame):
            self.rejected += 1
            return
        x = np.asarray(frame.samples, dtype=float)
        if x.ndim != 2 or x.shape[0] != len(self.channels) or x.shape[1] == 0 or frame.sample_rate_hz != self.fs_hz:
            self.rejected += 1
            return
        if not np.all(np.isfinite(x)):
            self.rejected += 1
            return
        with self._lock:
            self._ingest(frame.seq, x)

    def _ingest(self, seq: int, x: np.ndarray) -> None:
        missing = 0
        if self._next_seq is not None:
            ahead = (seq - self._next_seq) % _SEQ_MOD
            if ahead >= _SEQ_MOD // 2:  # an old or repeated block
                self.rejected += 1
                return
            missing = ahead * self._last_block_n
        first = self._next_index + missing
        try:
            out = self.stream.push(x, first_index=first)
        except EmgInputError:  # cannot happen for checked frames; never raise into Zenoh's thread
            self.rejected += 1
            return
        if out.gap_before:
            self.gaps += 1
            self.missing_samples += out.gap_before
            # Decimation buckets do not straddle a gap.
            n = len(self.channels)
            self._carry_raw = np.zeros((n, 0))
            self._carry_env = np.zeros((n, 0))
        self.frames += 1
        self._next_seq = (seq + 1) % _SEQ_MOD
        self._next_index = first + x.shape[1]
        self._last_block_n = x.shape[1]
        self._carry_raw = self._append(self.raw, self._carry_raw, x, self.raw_decimation, peak=True)
        self._carry_env = self._append(self.envelope, self._carry_env, out.envelope, self.envelope_decimation, peak=False)

    def _append(self, ring: FloatRing, carry: np.ndarray, block: np.ndarray, k: int, *, peak: bool) -> np.ndarray:
        data = np.concatenate([carry, block], axis=1)
        m = data.shape[1] // k
        if m == 0:
            return data
        start = self._next_index - data.shape[1]  # sample index of data[:, 0]
        used = data[:, : m * k]
        values = _peak_pick(used, k) if peak else used[:, ::k]
        t = (start + np.arange(m) * k) / self.fs_hz
        ring.extend(np.column_stack([t, values.T]))
        return data[:, m * k :]

    # -- viewers ----------------------------------------------------------------------
    def cursors(self, backlog_s: float = 10.0) -> tuple[int, int]:
        """Cursors that start a new viewer ``backlog_s`` back."""
        raw_back = int(backlog_s * self.fs_hz / self.raw_decimation)
        env_back = int(backlog_s * self.fs_hz / self.envelope_decimation)
        return max(0, self.raw.total - raw_back), max(0, self.envelope.total - env_back)

    def message_since(self, cursors: tuple[int, int]) -> tuple[dict | None, tuple[int, int]]:
        """The ``{"type": "emg", ...}`` message of what is new since ``cursors``, or None.

        Returns
        -------
        message : dict or None
            ``channels``, ``unit`` (V), ``raw`` and ``envelope`` as
            ``{"t_s": [...], <channel>: [...]}``, and the counters ``frames``,
            ``gaps``, ``missing_samples``, ``rejected``.
        cursors : (int, int)
        """
        raw_rows, env_rows, next_cursors = self.rows_since(cursors)
        return self.message(raw_rows, env_rows), next_cursors

    def rows_since(self, cursors: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """The raw and envelope rows from ``cursors`` on, and the next cursors.

        The pair of cursors and next cursors names the rows exactly (a row never
        changes once written), so viewers that ask for the same pair may share
        one encoding of :meth:`message` (``backend.session.views``).
        """
        raw_rows, raw_cursor = self.raw.since(cursors[0])
        env_rows, env_cursor = self.envelope.since(cursors[1])
        return raw_rows, env_rows, (raw_cursor, env_cursor)

    def message(self, raw_rows: np.ndarray, env_rows: np.ndarray) -> dict | None:
        """The ``{"type": "emg", ...}`` message of these rows (see :meth:`message_since`); None if both are empty."""
        if len(raw_rows) == 0 and len(env_rows) == 0:
            return None

        def columns(rows: np.ndarray) -> dict[str, list[float]]:
            out = {"t_s": rows[:, 0].tolist()}
            for i, name in enumerate(self.channels):
                out[name] = rows[:, 1 + i].tolist()
            return out

        return {
            "type": "emg",
            "channels": list(self.channels),
            "unit": "V",
            "fs_hz": self.fs_hz,
            "raw": columns(raw_rows),
            "envelope": columns(env_rows),
            "frames": self.frames,
            "gaps": self.gaps,
            "missing_samples": self.missing_samples,
            "rejected": self.rejected,
        }

    @classmethod
    def for_device(cls, device_info: dict, **kw) -> "EmgRelay":
        """A relay for the EMG a device's ``info`` announces (channels, rate)."""
        emg = device_info.get("emg") or {}
        return cls(tuple(emg.get("channels") or CHANNEL_NAMES), fs_hz=float(emg.get("sample_rate_hz") or 1000.0), **kw)
