"""Ask the OS to run the calling thread as a real-time (SCHED_FIFO) thread.

A 1 kHz loop on a loaded 2-core machine loses whole milliseconds waiting for a
CPU behind web workers and JSON encoders; a FIFO priority puts it first in line
whenever it is runnable.  Without the privilege (no root, no CAP_SYS_NICE, a
container that forbids it) the thread keeps the normal policy and the caller
is told, so the loop still runs, only with more jitter.
"""

from __future__ import annotations

import logging
import os

__all__ = ["make_current_thread_realtime"]

log = logging.getLogger(__name__)


def make_current_thread_realtime(priority: int = 50) -> bool:
    """Set SCHED_FIFO at ``priority`` for the calling thread; True if granted."""
    if os.environ.get("REHAB_NO_REALTIME") or not hasattr(os, "sched_setscheduler"):
        return False
    try:
        # pid 0 is the calling thread on Linux: the policy is per thread.
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError) as exc:
        log.warning("real-time scheduling not granted (%s); the loop runs with normal priority", exc)
        return False
