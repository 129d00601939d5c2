"""Stopping a process on SIGTERM or SIGINT without deadlocking on a second signal."""

from __future__ import annotations

import signal
import threading

__all__ = ["set_on_signals"]


def set_on_signals(event: threading.Event, signums=(signal.SIGTERM, signal.SIGINT)) -> None:
    """Set ``event`` on any of ``signums`` (call from the main thread).

    ``Event.set`` takes a lock that is not reentrant, and Python runs a signal's
    handler in the main thread between any two bytecodes, also inside the first
    handler's ``set``. With ``lambda *_: event.set()`` a second signal there waited
    for the lock its own thread held, forever: a device node that got SIGTERM from
    ``rehab run`` and at once its parent-death SIGTERM lived on, an hour later still
    (its loop in the safe state, its main thread stuck). So only the first signal
    sets the event; it is marked fired before ``set`` is entered.
    """
    fired: list[int] = []

    def handler(signum, _frame) -> None:
        if fired:
            return
        fired.append(signum)
        event.set()

    for signum in signums:
        signal.signal(signum, handler)
