"""Warm processes: children that have opened Zenoh before a session needs them.

A session's worker and its recorder used to be new processes per session.
Their start-up is cheap for the web process (a fork-server child,
:mod:`backend.processes`), but not for the sessions already running: a new
Zenoh participant is announced to the mesh, and the router and every peer
(device nodes, running workers) set up routes or links to it at that moment.
So each opens Zenoh once and then serves session after session; a pool keeps
spares ready and takes them back when their session ends. In a steady clinic
day (a rotation of sessions on a fixed set of devices) nothing joins the mesh
after the first sessions.

A child's main is ``target(conn, zenoh_connect)``: it sends ``{"type":
"ready"}`` once Zenoh is open, then serves requests on its pipe; the pipe
closing means the web process is gone. What the requests are is the target's
own protocol (:func:`backend.session.worker._worker_main`,
:func:`backend.recording.process._recorder_main`).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from backend import processes

__all__ = ["WarmPool", "WarmProcess"]

log = logging.getLogger(__name__)

#: How long a new child may take to open Zenoh (a busy 2-core machine).
READY_TIMEOUT_S = 20.0


class WarmProcess:
    """One warm child process and the web process's end of its pipe."""

    def __init__(self, target: Callable, zenoh_connect: tuple[str, ...], name: str):
        ctx = processes.context()  # never a fork of the threaded server (backend.processes)
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=target, args=(child, tuple(zenoh_connect)), name=name, daemon=True)
        self.process.start()
        child.close()
        self.sessions_run = 0

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> bool:
        """Wait for the child's ``ready`` (its Zenoh session is open); False if it died or took too long."""
        try:
            if not self.conn.poll(timeout_s):
                return False
            return self.conn.recv().get("type") == "ready"
        except (EOFError, OSError):
            return False

    def alive(self) -> bool:
        return self.process.is_alive()

    def close(self) -> None:
        """End the child: closing its pipe tells it the web process is gone."""
        try:
            self.conn.close()
        except OSError:
            pass
        self.process.join(timeout=2.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=2.0)


class WarmPool:
    """Warm children of one kind for a backend's sessions.

    Parameters
    ----------
    target : callable
        The child's main, ``target(conn, zenoh_connect)``.
    zenoh_connect : tuple of str
        Where the children's Zenoh sessions connect (the backend's router).
    name : str
        The children's process name.
    spares : int
        Children kept ready beyond the running sessions' (1: one start at a
        time finds one ready; another start at the same moment waits for a new one).
    max_idle : int
        Idle children kept when sessions end; more are closed.
    """

    def __init__(self, target: Callable, zenoh_connect, *, name: str, spares: int = 1, max_idle: int = 2):
        self.target = target
        self.zenoh_connect = tuple(zenoh_connect)
        self.name = name
        self.spares = int(spares)
        self.max_idle = int(max_idle)
        self._idle: list[WarmProcess] = []
        self._lock = threading.Lock()
        self._starting = 0
        self._closed = False
        self.started = 0  # children started in all (a figure for tests and benches)

    def acquire(self) -> WarmProcess:
        """A ready child for a new session: a warm one, or a new one started now.

        Raises
        ------
        RuntimeError
            If a new child does not come up.
        """
        child = None
        with self._lock:
            while self._idle and child is None:
                candidate = self._idle.pop()
                if candidate.alive():
                    child = candidate
                else:
                    candidate.close()
        if child is None:
            child = self._start_child()
            if not child.wait_ready():
                child.close()
                raise RuntimeError(f"the {self.name.replace('-', ' ')} did not start")
        self._replenish()
        child.sessions_run += 1
        return child

    def warm(self) -> None:
        """Start the spares now, in the background (at a backend's start, before any session runs)."""
        self._replenish()

    def release(self, child: WarmProcess) -> None:
        """Take back a child whose session ended cleanly (it said ``idle``)."""
        with self._lock:
            if not self._closed and child.alive() and len(self._idle) < self.max_idle:
                self._idle.append(child)
                return
        child.close()

    def discard(self, child: WarmProcess) -> None:
        """Close a child that did not end its session cleanly."""
        child.close()

    def idle(self) -> int:
        with self._lock:
            return len(self._idle)

    def close(self) -> None:
        """Close the idle children (at shutdown); busy ones end with their sessions."""
        with self._lock:
            self._closed = True
            idle, self._idle = self._idle, []
        for child in idle:
            child.close()

    def _start_child(self) -> WarmProcess:
        with self._lock:
            self.started += 1
        return WarmProcess(self.target, self.zenoh_connect, self.name)

    def _replenish(self) -> None:
        """Start spares in the background until ``spares`` are idle or starting."""
        with self._lock:
            missing = self.spares - len(self._idle) - self._starting
            if self._closed or missing <= 0:
                return
            self._starting += missing
        for _ in range(missing):
            threading.Thread(target=self._start_spare, name=f"{self.name}-spare", daemon=True).start()

    def _start_spare(self) -> None:
        child = None
        try:
            child = self._start_child()
            ready = child.wait_ready()
        except Exception:  # a spare is a convenience: the next start makes one itself
            log.exception("could not start a spare %s", self.name)
            ready = False
        with self._lock:
            self._starting -= 1
            keep = ready and not self._closed
            if keep:
                self._idle.append(child)
        if not keep and child is not None:
            child.close()
