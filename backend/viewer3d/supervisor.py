"""The web process's side of the 3-D view: start the viewer process when needed, feed it.

The viewer process (:mod:`backend.viewer3d.server`) is started lazily, when the
first cable session of this backend is running, not at backend start: it costs
about a second of CPU and 100 MB to start (viser, trimesh), and most nodes
(and most test backends) never run a cable robot.  By the time a browser opens
the live page of that first session, the session's own worker (which also
takes about a second) has started, and so has the viewer.  Once started it
stays until the backend stops, and it is restarted (at most every
:data:`RESTART_BACKOFF_S`) if it dies while cable sessions run.

All the web process does for it is one thread that wakes every
:data:`POLL_INTERVAL_S`: it reads the session manager's list, sends the table
of cable sessions when it changed, and keeps the viewer's latest status.
"""

from __future__ import annotations

import importlib.util
import logging
import multiprocessing
import threading
import time

from backend.viewer3d.server import ViewerSpec, viewer_main

__all__ = ["Viewer3DSupervisor", "cable_session_table", "POLL_INTERVAL_S", "RESTART_BACKOFF_S"]

log = logging.getLogger(__name__)

POLL_INTERVAL_S = 0.5
RESTART_BACKOFF_S = 5.0
READY_TIMEOUT_S = 30.0
# Finished cable sessions the dropdown keeps showing (their last pose stays drawn).
KEEP_FINISHED = 5


def cable_session_table(sessions) -> list[dict]:
    """The viewer's table from the session manager's ``Session`` objects (cable ones only).

    Live sessions first, then at most :data:`KEEP_FINISHED` finished ones.
    """
    table, finished = [], 0
    for s in sessions:
        if getattr(s, "device_kind", None) != "cable":
            continue
        state = s.runner.state.value
        done = s.runner.state.finished
        if done:
            finished += 1
            if finished > KEEP_FINISHED:
                continue
        table.append(
            {
                "session_id": s.id,
                "device_id": s.spec.device_id,
                "state": state,
                "started_at": s.started_at.isoformat(),
                "channels": list(s.runner.spec.law.channels),
                "device_info": {k: s.runner.spec.device_info.get(k) for k in ("leg", "cables")},
            }
        )
    return table


class Viewer3DSupervisor:
    """Starts, feeds and stops the viewer process for a backend node.

    Parameters
    ----------
    site : str
        The node's site.
    port : int
        The port the viewer should listen on (``REHAB_VISER_PORT``).
    zenoh_connect : list of str
        Where the viewer's Zenoh session connects (the node's router).
    list_sessions : callable
        Returns the session manager's sessions (``SessionManager.list``).
    """

    def __init__(self, *, site: str, port: int, zenoh_connect: list[str], list_sessions):
        self._spec = ViewerSpec(site=site, port=int(port), zenoh_connect=tuple(zenoh_connect))
        self._list_sessions = list_sessions
        self._process = None
        self._conn = None
        self._last_table: list[dict] | None = None
        self._last_start = -float("inf")
        self._status: dict = {}
        self.bound_port: int | None = None
        self.starts = 0
        # Without viser the process could only die at its first import, every few seconds.
        self.available = importlib.util.find_spec("viser") is not None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="viewer3d-supervisor", daemon=True)

    @property
    def configured_port(self) -> int:
        return self._spec.port

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.is_alive() and self.bound_port is not None

    def start(self) -> None:
        """Start following the sessions (the viewer process itself starts when needed)."""
        if not self.available:
            log.warning("viser is not installed: no 3-D view of the cable robot")
            return
        self._thread.start()

    def info(self) -> dict:
        """Running or not, the bound port, and the viewer's per-session counters."""
        return {
            "available": self.available,
            "running": self.running,
            "port": self.bound_port if self.running else None,
            "viewers": self._status.get("viewers", 0) if self.running else 0,
            "sessions": dict(self._status.get("sessions", {})) if self.running else {},
        }

    def _spawn(self) -> None:
        ctx = multiprocessing.get_context("spawn")  # no fork of a threaded server
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=viewer_main, args=(self._spec, child), name="viewer3d", daemon=True)
        self._process.start()
        child.close()
        self._last_start = time.monotonic()
        self._last_table = None
        self.bound_port = None
        self.starts += 1
        log.info("3-D viewer process started (pid %s), asking for port %d", self._process.pid, self._spec.port)

    def _read(self) -> None:
        while self._conn is not None and self._conn.poll(0):
            try:
                message = self._conn.recv()
            except (EOFError, OSError):
                self._conn = None
                return
            if message.get("type") == "ready":
                self.bound_port = int(message["port"])
                log.info("3-D viewer listening on %s:%d", self._spec.host, self.bound_port)
            elif message.get("type") == "status":
                self._status = message

    def poll_once(self) -> None:
        """One supervision step (the thread calls it every :data:`POLL_INTERVAL_S`)."""
        if not self.available:
            return
        table = cable_session_table(self._list_sessions())
        alive = self._process is not None and self._process.is_alive()
        if not alive:
            if self._process is not None:
                log.warning("3-D viewer process exited (code %s)", self._process.exitcode)
                self._process, self._conn, self.bound_port, self._status = None, None, None, {}
            # Not while a session is starting: its worker and recorder processes are
            # spawning then, and on a small machine the viewer's start (a second or
            # more of CPU) delayed the first commands past the device's watchdog.
            running = any(e["state"] == "running" for e in table)
            if running and time.monotonic() - self._last_start >= RESTART_BACKOFF_S:
                self._spawn()
            else:
                return
        self._read()
        if table != self._last_table and self._conn is not None:
            try:
                self._conn.send({"type": "sessions", "sessions": table})
                self._last_table = table
            except (BrokenPipeError, OSError):
                self._conn = None

    def _run(self) -> None:
        while not self._stop.wait(POLL_INTERVAL_S):
            try:
                self.poll_once()
            except Exception:  # the live view is a convenience: never take the backend down
                log.exception("3-D viewer supervision failed")

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the viewer process and the supervising thread."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout_s)
        if self._process is not None:
            if self._conn is not None:
                try:
                    self._conn.send({"type": "stop"})
                except (BrokenPipeError, OSError):
                    pass
            self._process.join(timeout=timeout_s)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(timeout=2.0)
