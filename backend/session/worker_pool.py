"""Warm session workers (:mod:`backend.warm_pool`).

A worker opens Zenoh once and runs session after session
(:func:`backend.session.worker._worker_main`). Every request a worker gets
carries its session id, and a worker drops one for another session, so a late
stop of an ended session never reaches the next one on the same worker.
"""

from __future__ import annotations

from backend.session.worker import _worker_main  # the child's side
from backend.warm_pool import WarmPool

__all__ = ["WorkerPool"]


class WorkerPool(WarmPool):
    """Warm workers for a backend's sessions (see :class:`backend.warm_pool.WarmPool`)."""

    def __init__(self, zenoh_connect, *, spares: int = 1, max_idle: int = 2):
        super().__init__(_worker_main, zenoh_connect, name="session-worker", spares=spares, max_idle=max_idle)
