"""Warm session workers: processes that have opened Zenoh before a session needs them.

A session's worker used to be a new process per session. Its start-up is
cheap for the web process (a fork-server child, :mod:`backend.processes`), but
not for the sessions already running: a new Zenoh peer is announced to the
whole mesh, and every device node and running worker opens a link to it at
that moment. So a worker now opens Zenoh once and runs session after session
(:func:`backend.session.worker._worker_main`); the pool keeps one spare ready
and takes workers back when their session ends. In a steady clinic day
(a rotation of sessions on a fixed set of devices) no peer joins the mesh
after the first sessions.

Every request a worker gets carries its session id, and a worker drops one
for another session, so a late stop of an ended session never reaches the
next one on the same worker.
"""

from __future__ import annotations

import logging
import threading
from backend import processes
from backend.session.worker import _worker_main  # the child's side

__all__ = ["WarmWorker", "WorkerPool"]

log = logging.getLogger(__name__)

#: How long a new worker may take to open Zenoh (a busy 2-core machine).
READY_TIMEOUT_S = 20.0


class WarmWorker:
    """One worker process and the web process's end of its pipe."""

    def __init__(self, zenoh_connect: tuple[str, ...]):
        ctx = processes.context()  # never a fork of the threaded server (backend.processes)
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, tuple(zenoh_connect)), name="session-worker",
                                   daemon=True)
        self.process.start()
        child.close()
        self.sessions_run = 0

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> bool:
        """Wait for the worker's ``ready`` (its Zenoh session is open); False if it died or took too long."""
        try:
            if not self.conn.poll(timeout_s):
                return False
            return self.conn.recv().get("type") == "ready"
        except (EOFError, OSError):
            return False

    def alive(self) -> bool:
        return self.process.is_alive()

    def close(self) -> None:
        """End the worker: closing its pipe tells it the web process is gone."""
        try:
            self.conn.close()
        except OSError:
            pass
        self.process.join(timeout=2.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=2.0)


class WorkerPool:
    """Warm workers for a backend's sessions.

    Parameters
    ----------
    zenoh_connect : tuple of str
        Where the workers' Zenoh peers connect (the backend's router).
    spares : int
        Workers kept ready beyond the running sessions' (1: one start at a time
        finds one ready; another start at the same moment waits for a new one).
    max_idle : int
        Idle workers kept when sessions end; more are closed.
    """

    def __init__(self, zenoh_connect, *, spares: int = 1, max_idle: int = 2):
        self.zenoh_connect = tuple(zenoh_connect)
        self.spares = int(spares)
        self.max_idle = int(max_idle)
        self._idle: list[WarmWorker] = []
        self._lock = threading.Lock()
        self._starting = 0
        self._closed = False
        self.started = 0  # workers started in all (a figure for tests and benches)

    def acquire(self) -> WarmWorker:
        """A ready worker for a new session: a warm one, or a new one started now.

        Raises
        ------
        RuntimeError
            If a new worker does not come up.
        """
        worker = None
        with self._lock:
            while self._idle and worker is None:
                candidate = self._idle.pop()
                if candidate.alive():
                    worker = candidate
                else:
                    candidate.close()
        if worker is None:
            worker = self._start_worker()
            if not worker.wait_ready():
                worker.close()
                raise RuntimeError("the session worker did not start")
        self._replenish()
        worker.sessions_run += 1
        return worker

    def release(self, worker: WarmWorker) -> None:
        """Take back a worker whose session ended cleanly (it said ``idle``)."""
        with self._lock:
            if not self._closed and worker.alive() and len(self._idle) < self.max_idle:
                self._idle.append(worker)
                return
        worker.close()

    def discard(self, worker: WarmWorker) -> None:
        """Close a worker that did not end its session cleanly."""
        worker.close()

    def idle(self) -> int:
        with self._lock:
            return len(self._idle)

    def close(self) -> None:
        """Close the idle workers (at shutdown); busy ones end with their sessions."""
        with self._lock:
            self._closed = True
            idle, self._idle = self._idle, []
        for worker in idle:
            worker.close()

    def _start_worker(self) -> WarmWorker:
        with self._lock:
            self.started += 1
        return WarmWorker(self.zenoh_connect)

    def _replenish(self) -> None:
        """Start spares in the background until ``spares`` are idle or starting."""
        with self._lock:
            missing = self.spares - len(self._idle) - self._starting
            if self._closed or missing <= 0:
                return
            self._starting += missing
        for _ in range(missing):
            threading.Thread(target=self._start_spare, name="session-worker-spare", daemon=True).start()

    def _start_spare(self) -> None:
        worker = None
        try:
            worker = self._start_worker()
            ready = worker.wait_ready()
        except Exception:  # a spare is a convenience: the next start makes one itself
            log.exception("could not start a spare session worker")
            ready = False
        with self._lock:
            self._starting -= 1
            keep = ready and not self._closed
            if keep:
                self._idle.append(worker)
        if not keep and worker is not None:
            worker.close()
