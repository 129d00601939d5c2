"""A browser's WebSocket on a session's live stream, read in a thread (the two-backend and demo tests)."""

from __future__ import annotations

import json
import threading
import time

import httpx
from websockets.exceptions import WebSocketException
from websockets.sync.client import connect

__all__ = ["StreamWatcher"]


class StreamWatcher:
    """Open ``/api/sessions/<id>/stream`` on ``base_url`` as ``client``'s user; keep every message with its arrival time.

    Raises
    ------
    websockets.exceptions.WebSocketException
        If the backend refuses the stream (it closes before accepting: HTTP 403).
    """

    def __init__(self, base_url: str, client: httpx.Client, session_id: str, *, open_timeout_s: float = 15.0):
        url = base_url.replace("http", "ws", 1) + f"/api/sessions/{session_id}/stream"
        cookie = "; ".join(f"{k}={v}" for k, v in client.cookies.items())
        self.ws = connect(url, open_timeout=open_timeout_s, additional_headers={"Cookie": cookie})
        self.messages: list[tuple[float, dict]] = []  # (time.monotonic() at arrival, message)
        self.close_code: int | None = None
        self._thread = threading.Thread(target=self._read, name="stream-watcher", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            for raw in self.ws:
                self.messages.append((time.monotonic(), json.loads(raw)))
        except WebSocketException:
            pass
        self.close_code = self.ws.close_code

    def join(self, timeout_s: float) -> bool:
        """Wait for the server to close the stream; False if it is still open after ``timeout_s``."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def close(self) -> None:
        self.ws.close()

    def telemetry(self, until: float = float("inf")) -> tuple[list[float], list[dict]]:
        """Arrival times of the telemetry messages that came before ``until``, and their samples."""
        found = [(t, m["samples"]) for t, m in list(self.messages) if m["type"] == "telemetry" and t < until]
        return [t for t, _ in found], [s for _, s in found]

    def samples(self, channel: str = "t_s") -> list[float]:
        """Every value of ``channel`` received so far."""
        return [v for _, m in list(self.messages) if m["type"] == "telemetry" for v in m["samples"].get(channel, [])]

    def sessions(self) -> list[dict]:
        """The ``session`` messages received so far."""
        return [m["session"] for _, m in list(self.messages) if m["type"] == "session"]
