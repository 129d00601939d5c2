"""Heavy computation (stability maps, fits, designs) in worker processes.

The web process relays live telemetry to the browsers; a numpy job of a few
hundred milliseconds in one of its threads holds the GIL often enough to stall
those streams. So analyses that take more than a few milliseconds run here, in
a small pool of separate processes, and the route awaits the result.

Functions sent to the pool must be importable at module level (they are
pickled by reference) and take and return plain, picklable values.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

from backend import processes

__all__ = ["ComputePool", "ComputeUnavailable", "JobError", "exit_with", "run_for_request"]

log = logging.getLogger(__name__)


class ComputeUnavailable(RuntimeError):
    """A worker died during the job (it may be retried)."""


class JobError(Exception):
    """An HTTP error a job raises in its worker: ``JobError(status, message)``
    (plain ``args``, so it survives the trip back through pickle)."""


def _alive(pid: int) -> bool:
    """Is process ``pid`` running (a zombie, exited but not yet reaped, is not)?"""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the kernel instead
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        return True


def exit_with(parent_pid: int) -> None:
    """Exit this process (at once, ``os._exit``) within a second of ``parent_pid`` ending.

    For processes made by a fork server (the compute workers, the progress
    manager): their parent is the fork server, not the web process, so nothing
    tells them when the web process is gone (killed, or exited before its
    shutdown reached them); they watch for themselves rather than linger with
    their memory.
    """

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if not _alive(parent_pid):
                os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _init_worker(parent_pid: int) -> None:
    # Analyses wait for a free core; the web process, the session loops and the
    # device nodes do not wait for them.
    try:
        os.nice(5)
    except OSError:
        pass
    exit_with(parent_pid)


def _warm() -> int:
    # Import the analysis stack once, so the first real request does not pay for it.
    import numpy  # noqa: F401
    import scipy.signal  # noqa: F401

    import backend.stability.regions  # noqa: F401

    return os.getpid()


class ComputePool:
    """A process pool for the analyses of the API.

    Parameters
    ----------
    workers : int
        Number of worker processes. One is enough on a small machine: jobs
        queue, and the web process keeps its core for the live streams.
    """

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers
        # The fork server (backend.processes): never fork the threaded web process.
        self._context = processes.context()
        self._executor: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def _pool(self) -> ProcessPoolExecutor:
        with self._lock:  # the warm-up thread and a first request may race here
            return self._pool_locked()

    def _pool_locked(self) -> ProcessPoolExecutor:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=self._context, initializer=_init_worker, initargs=(os.getpid(),)
            )
        return self._executor

    def start(self) -> None:
        """Start the workers and import the analysis modules in them, in the
        background: the first child waits for the fork server's imports, which
        must not hold up the web server's start."""

        def warm() -> None:
            try:
                pool = self._pool()
                for _ in range(self.workers):
                    pool.submit(_warm)
            except Exception:  # shut down meanwhile: the first job starts it again
                log.debug("compute pool warm-up skipped", exc_info=True)

        threading.Thread(target=warm, name="compute-warm-up", daemon=True).start()

    async def run(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Run ``fn(*args, **kwargs)`` in a worker and return its result.

        Exceptions raised by ``fn`` are re-raised here unchanged.

        Raises
        ------
        ComputeUnavailable
            If a worker died during the job; the pool is rebuilt for the next
            call (a closed pool is also rebuilt on demand).
        """
        executor, future = self._submit(fn, args, kwargs)
        try:
            return await asyncio.wrap_future(future)
        except BrokenProcessPool as exc:
            raise self._broken(executor) from exc

    def call(self, fn: Callable[..., Any], /, *args: Any, timeout_s: float | None = None, **kwargs: Any) -> Any:
        """:meth:`run` for a caller in a worker thread (blocks it, not the event loop).

        Raises
        ------
        ComputeUnavailable
            Also when the result is not there within ``timeout_s`` (the pool busy
            with a long fit); the job itself still runs to its end.
        """
        executor, future = self._submit(fn, args, kwargs)
        try:
            return future.result(timeout=timeout_s)
        except BrokenProcessPool as exc:
            raise self._broken(executor) from exc
        except concurrent.futures.TimeoutError as exc:
            raise ComputeUnavailable(f"the computation pool is busy (no result within {timeout_s:g} s); try again") from exc

    def _submit(self, fn: Callable[..., Any], args: tuple, kwargs: dict):
        try:
            executor = self._pool()
            return executor, executor.submit(fn, *args, **kwargs)
        except RuntimeError as exc:  # shut down
            raise ComputeUnavailable(str(exc)) from exc

    def _broken(self, executor: ProcessPoolExecutor) -> ComputeUnavailable:
        with self._lock:  # a new pool next time, unless another job has built it already
            if self._executor is executor:
                self._executor = None
        return ComputeUnavailable("a computation worker died; try again")

    def close(self) -> None:
        """Stop the workers now (pending jobs are cancelled, a running one is killed)."""
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is not None:
            # The executor's own shutdown only asks; the web process may exit first.
            processes_ = list(getattr(executor, "_processes", {}).values())
            executor.shutdown(wait=False, cancel_futures=True)
            for process in processes_:
                process.terminate()


async def run_for_request(request, fn: Callable[..., Any], *args: Any) -> Any:
    """Run ``fn(*args)`` in the app's compute pool for a route.

    A :class:`JobError` becomes that HTTP error, a dead worker a 503. An app
    without the lifespan's pool (a test's bare app) gets one on first use.
    """
    from fastapi import HTTPException

    pool = getattr(request.app.state, "compute", None)
    if pool is None:
        pool = request.app.state.compute = ComputePool()
    try:
        return await pool.run(fn, *args)
    except JobError as exc:
        raise HTTPException(exc.args[0], exc.args[1]) from None
    except ComputeUnavailable as exc:
        raise HTTPException(503, str(exc)) from None
