"""Real-time scheduling for the threads that carry a control loop's frames.

A 100 Hz loop on a loaded 2-core machine loses whole milliseconds waiting for a
CPU behind web workers and JSON encoders; a FIFO priority puts it first in line
whenever it is runnable.  Without the privilege (no root, no CAP_SYS_NICE, a
container that forbids it) the thread keeps the normal policy and the caller
is told, so the loop still runs, only with more jitter.

The order matters.  A FIFO thread is never preempted by another FIFO thread of
the same priority, so a process that does its start-up work (opening Zenoh,
building a controller, a garbage-collector pass) at FIFO holds both cores of a
small machine away from every running session's frames: we measured 115-145 ms
command gaps on three running devices at once while a fourth session's worker
started at FIFO. So a process starts at the normal policy, sets everything up,
and only then promotes its loop thread (:func:`make_current_thread_realtime`)
and Zenoh's runtime threads (:func:`promote_zenoh_threads`), which carry the
frames between the loop and the network.
"""

from __future__ import annotations

import hashlib
import logging
import os
import sys
import threading

__all__ = [
    "LOOP_PRIORITY",
    "ZENOH_PRIORITY",
    "SUPPORT_PRIORITY",
    "ROUTER_PRIORITY",
    "PLANT_PRIORITY",
    "make_current_thread_realtime",
    "make_current_thread_normal",
    "promote_zenoh_threads",
    "thread_ids",
    "lower_process_priority",
    "boot_id",
    "choose_cpu",
    "pin_process_to_cpu",
    "shorten_gil_switch_interval",
    "set_process_cpus",
    "allowed_cpus",
    "colocated_cpu",
]

log = logging.getLogger(__name__)

#: SCHED_FIFO priority of a control loop's own thread (device node or session worker).
LOOP_PRIORITY = 50
#: Below the loops: Zenoh's threads only move frames, and a spinning one must not
#: hold a loop off its CPU (the kernel's RT throttling caps all FIFO work at 95 %).
ZENOH_PRIORITY = 45
#: A backend's embedded router: it routes the frames of devices that are its Zenoh
#: clients, so above every normal process; but below the frame-carrying threads of
#: the loops' own processes, since its bursts (a new client's handshake and
#: declarations at each session start) held them off a CPU at equal priority.
ROUTER_PRIORITY = 42
#: Below all those: the other Python threads of a real-time process (a worker's
#: telemetry thread). They hold the GIL now and then, so they must not wait
#: behind normal processes while holding it (a priority inversion).
SUPPORT_PRIORITY = 40
#: A simulated device's physics, once its period's frames are out: still above every
#: normal process (it must finish within the period), below every frame's path.
PLANT_PRIORITY = 30

#: The interpreter's switch interval in a process with a real-time loop [s]. A thread
#: waiting for the GIL gets it after at most this long, even if the holder does pure
#: Python all along; at the default 5 ms a worker's telemetry thread or a Zenoh callback
#: holding the GIL could keep a 10 ms loop waiting for half its period. (In the soak the
#: waits were not what set the p99: 120 s days alternated at 5 and 0.2 ms gave the same
#: figures, 2.7-3.1 % of the period at the median session; this bounds the worst case.)
REALTIME_SWITCH_INTERVAL_S = 0.0002

# Names zenoh's runtime gives its threads (tokio pools: application, network,
# acceptor, transmit and receive); Python threads are unnamed.
_ZENOH_THREAD_PREFIXES = ("app-", "net-", "acc-", "tx-", "rx-")


def _disabled() -> bool:
    return bool(os.environ.get("REHAB_NO_REALTIME")) or not hasattr(os, "sched_setscheduler")


def make_current_thread_realtime(priority: int = LOOP_PRIORITY) -> bool:
    """Set SCHED_FIFO at ``priority`` for the calling thread; True if granted."""
    if _disabled():
        return False
    try:
        # pid 0 is the calling thread on Linux: the policy is per thread.
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError) as exc:
        log.warning("real-time scheduling not granted (%s); the loop runs with normal priority", exc)
        return False


def shorten_gil_switch_interval(interval_s: float = REALTIME_SWITCH_INTERVAL_S) -> None:
    """Set the interpreter's switch interval for a process that runs a real-time loop.

    The GIL goes to the thread of highest priority that waits for it once the
    holder has run ``interval_s`` (or blocks sooner): the loop then waits at most
    that long for a lower thread of its process (:data:`REALTIME_SWITCH_INTERVAL_S`).
    """
    sys.setswitchinterval(interval_s)


def make_current_thread_normal() -> None:
    """Return the calling thread to the normal policy (a warm worker between sessions)."""
    if _disabled():
        return
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (PermissionError, OSError):
        pass


def thread_ids() -> set[int]:
    """The ids of this process's threads now (empty where /proc is not there)."""
    try:
        return {int(tid) for tid in os.listdir("/proc/self/task")}
    except OSError:
        return set()


def promote_zenoh_threads(started_since: set[int] | None = None, priority: int = ZENOH_PRIORITY) -> int:
    """Give this process's Zenoh threads SCHED_FIFO at ``priority``.

    Those are the runtime's named threads (receive, transmit, network) and,
    with ``started_since`` (the :func:`thread_ids` from before the Zenoh
    session was opened and declared), every thread started since: zenoh-python
    runs each Python callback in a thread of its own, and a device's command
    callback at the normal policy waited behind CPU-bound processes for tens
    of milliseconds. Call it once the session is open and declared; threads
    Zenoh starts later are started by these and inherit the policy, so what
    such a thread does holds the CPU from every other Zenoh thread of this
    priority (why the node configs turn Zenoh's shared memory off:
    :mod:`hardware.zenoh_config`).

    Returns
    -------
    int
        How many threads were promoted (0 without the privilege).
    """
    if _disabled():
        return 0
    promoted = 0
    current = threading.get_native_id()
    for tid in sorted(thread_ids()):
        if tid == current:
            continue
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
        except OSError:  # the thread ended meanwhile
            continue
        if not name.startswith(_ZENOH_THREAD_PREFIXES) and (started_since is None or tid in started_since):
            continue
        try:
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
            promoted += 1
        except (PermissionError, OSError):
            return promoted
    return promoted


def lower_process_priority(niceness: int = 10) -> None:
    """Lower the calling thread (and the threads it starts later) to ``niceness``.

    For background work beside the loops: recorders, compute workers, new
    processes starting up. Errors are ignored: it is a courtesy, not a guarantee.
    """
    try:
        os.setpriority(os.PRIO_PROCESS, 0, niceness)
    except (AttributeError, OSError):
        pass


# -- one CPU for a simulated device and its session ---------------------------------
#
# This VM's host caps its CPU time: with both vCPUs busy, one of them is now and
# then descheduled for a whole 100 ms quota period (a perf sched trace shows no
# event at all on that CPU for 100.5-101.5 ms; each of the soak's faults was one).
# Every thread that is on, or woken onto, that vCPU waits for it. A simulated
# device on the healthy vCPU then sees its worker fall silent for longer than any
# watchdog we may choose, and trips. A simulated device is part of the machine it
# runs on, so it should share that machine's stalls, as it does when the whole VM
# stops (the node's watchdog counts device time): the node and its session's
# worker are pinned to the same CPU, and a stall of that CPU stops both.
# A real device has a CPU of its own, and there such a stall is a fault.


def boot_id() -> str | None:
    """This machine's boot id (``/proc/sys/kernel/random/boot_id``), None where absent."""
    try:
        with open("/proc/sys/kernel/random/boot_id") as f:
            return f.read().strip()
    except OSError:
        return None


def allowed_cpus() -> list[int]:
    """The CPUs this thread may run on, sorted (empty where unknown)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def choose_cpu(name: str, index: int | None = None) -> int | None:
    """The CPU a device node named ``name`` pins itself to, None on a 1-CPU machine.

    ``index`` (the device's place in a list started together, as ``rehab run``
    does) spreads devices round-robin; without it the CPU follows from a hash
    of the name, so a node restarted alone lands where it was.
    """
    cpus = allowed_cpus()
    if len(cpus) < 2:
        return None
    if index is None:
        index = int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "big")
    return cpus[index % len(cpus)]


def pin_process_to_cpu(cpu: int) -> bool:
    """Pin every thread of this process, and the threads they start later, to ``cpu``.

    Returns False (and changes nothing further) where the CPU is not allowed.
    """
    return set_process_cpus({cpu})


def set_process_cpus(cpus) -> bool:
    """Allow every thread of this process, and the threads they start later, on ``cpus`` only.

    Returns False where that is refused (the CPUs are not allowed; no affinity on this OS).
    """
    cpus = set(cpus)
    if not cpus:
        return False
    try:
        os.sched_setaffinity(0, cpus)  # the calling thread: threads it starts inherit it
        for tid in thread_ids():
            try:
                os.sched_setaffinity(tid, cpus)
            except OSError:  # the thread ended meanwhile
                pass
        return True
    except (AttributeError, OSError, ValueError) as exc:
        log.warning("could not pin to CPUs %s (%s)", sorted(cpus), exc)
        return False


def colocated_cpu(device_info: dict) -> int | None:
    """The CPU to share with a device, from its ``info``: only a node on this machine.

    A node reports ``placement: {"boot_id", "cpu"}`` once it has pinned itself;
    a device on another machine (another boot id) or unpinned gives None.
    """
    placement = device_info.get("placement") or {}
    cpu = placement.get("cpu")
    if cpu is None or placement.get("boot_id") != boot_id() or cpu not in allowed_cpus():
        return None
    return int(cpu)
