"""How the web process starts its children: session workers, recorders, compute
workers.

Never ``fork``: the web process has Zenoh, database and server threads that a
forked child would inherit in an undefined state. ``spawn`` is safe but starts
a fresh interpreter that imports numpy, scipy and Zenoh again: a second or two
per child on a small machine, twice per session start (recorder and worker).
So children come from a *fork server*: a clean process, started once, that has
imported those modules (and opened nothing) and forks a child in milliseconds.
"""

from __future__ import annotations

import multiprocessing
import threading

__all__ = ["PRELOAD", "context"]

#: Imported once in the fork server, so its children start with them loaded.
PRELOAD = (
    "numpy",
    "scipy.signal",
    "zenoh",
    "backend.session.worker",
    "backend.session.pneumatic_law",
    "backend.session.knee_law",
    "backend.session.cable_law",
    "backend.recording.process",
    "backend.stability.regions",
)

_lock = threading.Lock()
_configured = False


def context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context for the backend's children (the fork server)."""
    global _configured
    ctx = multiprocessing.get_context("forkserver")
    with _lock:
        if not _configured:
            # Takes effect when the fork server starts, i.e. at the first child.
            ctx.set_forkserver_preload(list(PRELOAD))
            _configured = True
    return ctx
