"""Progress of the identification runs, kept in the web process.

A rig run (:func:`backend.identification.service.rig_job`) works in a compute
worker (:mod:`backend.compute`); it reports each step
(:class:`~backend.identification.rig.RigProgress` as a dictionary) into a
queue of a small multiprocessing manager, and :func:`relay` moves the reports
into the app's :class:`ProgressRegistry`, which ``GET /api/identifications/{id}``
reads.  Progress is volatile on purpose: a restarted backend marks its running
rows failed (``service.mark_interrupted``), and their progress is gone with them.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import queue as queue_module
import threading
import time
from multiprocessing.managers import SyncManager
from typing import Any

from backend.compute import exit_with

__all__ = ["ProgressRegistry", "registry_of", "progress_queue", "relay", "LIVE_WINDOW_POINTS"]

#: Live samples kept per run: the newest record's last 4 s at the 100 Hz the worker sends.
LIVE_WINDOW_POINTS = 400

_manager = None
_manager_lock = threading.Lock()


class ProgressRegistry:
    """The latest progress of each running identification, with a window of its live samples.

    Examples
    --------
    >>> reg = ProgressRegistry()
    >>> reg.start(7, records=4, configuration="2")
    >>> reg.update(7, {"record": 1, "records": 4, "configuration": "2", "stage": "exciting", "fraction": 0.5,
    ...                "overall": 0.06, "live": {"t_s": [0.0, 0.01], "force_N": [1.0, 2.0], "displacement_m": [0.0, 1e-4]}})
    >>> p = reg.get(7)
    >>> p["stage"], p["live"]["force_N"], p["live"]["record"]
    ('exciting', [1.0, 2.0], 1)
    >>> reg.finish(7); reg.get(7) is None
    True
    """

    def __init__(self, window_points: int = LIVE_WINDOW_POINTS):
        self.window_points = window_points
        self._rows: dict[int, dict[str, Any]] = {}
        self._lock = threading.Lock()

    def start(self, identification_id: int, *, records: int, configuration: str | None) -> None:
        """A run was accepted: it waits for a compute worker."""
        with self._lock:
            self._rows[identification_id] = {
                "record": 0, "records": records, "configuration": configuration, "stage": "queued",
                "fraction": 0.0, "overall": 0.0, "updated_at": time.time(), "live": None,
            }

    def update(self, identification_id: int, event: dict) -> None:
        """Take one report of the worker; live samples are appended to the record's window."""
        with self._lock:
            row = self._rows.get(identification_id)
            if row is None:
                return
            live = event.get("live")
            for key in ("record", "records", "configuration", "stage", "fraction", "overall", "suggestion",
                        # a device run's: the pose, its session, the sessions so far, the fit quality per record
                        "device_id", "angles_deg", "session_id", "session_ids", "fits", "fitted_records",
                        "stopping"):  # a device run's stop under way: its reason
                if key in event:
                    row[key] = event[key]
            row["updated_at"] = time.time()
            if live:
                window = row["live"]
                if window is None or window["record"] != event.get("record"):
                    window = row["live"] = {"record": event.get("record"), "configuration": event.get("configuration"),
                                            "t_s": [], "force_N": [], "displacement_m": []}
                for key in ("t_s", "force_N", "displacement_m"):
                    window[key].extend(live[key])
                    del window[key][: max(0, len(window[key]) - self.window_points)]

    def get(self, identification_id: int) -> dict | None:
        """A copy of the run's progress (``None`` once it ended, or if unknown)."""
        with self._lock:
            row = self._rows.get(identification_id)
            if row is None:
                return None
            out = dict(row)
            if row["live"] is not None:
                out["live"] = {k: (list(v) if isinstance(v, list) else v) for k, v in row["live"].items()}
            return out

    def snapshot(self) -> dict[int, dict]:
        """Copies of every running identification's progress, by id."""
        with self._lock:
            ids = list(self._rows)
        return {i: p for i in ids if (p := self.get(i)) is not None}

    def finish(self, identification_id: int) -> None:
        with self._lock:
            self._rows.pop(identification_id, None)


def registry_of(app) -> ProgressRegistry:
    """The app's registry (created on first use: one per app, as the ids are one database's)."""
    registry = getattr(app.state, "identification_progress", None)
    if registry is None:
        registry = app.state.identification_progress = ProgressRegistry()
    return registry


def progress_queue():
    """A queue a compute worker can write into (a proxy of a shared manager, started on first use; blocking)."""
    global _manager
    with _manager_lock:
        if _manager is None:
            # forkserver like the compute pool: the web process has threads a fork would copy mid-state.
            # It watches the web process, so a killed backend does not leave it behind.
            manager = SyncManager(ctx=multiprocessing.get_context("forkserver"))
            manager.start(exit_with, (os.getpid(),))
            _manager = manager
        return _manager.Queue()


async def relay(source, registry: ProgressRegistry, identification_id: int, job: asyncio.Future) -> None:
    """Move the worker's reports from ``source`` into ``registry`` until ``job`` is done (then drain what is left)."""

    def take(timeout_s: float):
        try:
            return source.get(timeout=timeout_s)
        except queue_module.Empty:
            return None
        except (EOFError, OSError, ConnectionError):  # the manager went away: no more progress
            return False

    while True:
        event = await asyncio.to_thread(take, 0.2)
        if event is False:
            return
        if event is not None:
            registry.update(identification_id, event)
        elif job.done():
            return
