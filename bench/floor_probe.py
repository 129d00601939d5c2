"""The machine's own floor for a periodic loop, measured beside a benchmark.

A thread pinned to one CPU at a FIFO priority above every loop of ours wakes on
a fixed grid of the monotonic clock and notes how late each wake-up came. Our
processes cannot delay it (it preempts them all), so its lateness is the
machine's: the host descheduling the vCPU, kernel paths that do not preempt,
interrupts. On these shared VMs that changes by the minute, and the CPU steal
counter does not always show it; a loop's period error cannot be lower than
this floor on its CPU, so a benchmark prints the two side by side.

    python -m bench.floor_probe --cpu 0 --duration-s 60 --out floor.json
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time

from backend.session.histogram import DurationHistogram
from hardware.phases import next_tick_s
from hardware.realtime import LOOP_PRIORITY, make_current_thread_realtime, pin_process_to_cpu
from hardware.signals import set_on_signals

__all__ = ["PROBE_PRIORITY", "cpu_steal_ms", "probe", "main"]

#: Above every loop (LOOP_PRIORITY) so that none of ours can delay it.
PROBE_PRIORITY = LOOP_PRIORITY + 10
LATE_S = 0.001  # a wake-up later than this costs a 10 ms loop a tenth of its period


def cpu_steal_ms(cpu: int | None) -> float | None:
    """The CPU time the host took from ``cpu`` since boot [ms] (``/proc/stat``), or None.

    Steal counts the time a vCPU wanted to run and the host ran something else,
    whether it was waking a thread or running one: the stalls of running work
    that a wake-up probe does not see (docs/ARCHITECTURE.md).
    """
    if cpu is None:
        return None
    try:
        with open("/proc/stat") as f:
            for line in f:
                fields = line.split()
                if fields[0] == f"cpu{cpu}":
                    return int(fields[8]) * 1e3 / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        pass
    return None


def probe(period_s: float, stop: threading.Event, window_s: float = 30.0, cpu: int | None = None) -> dict:
    """Wake every ``period_s`` until ``stop`` is set; the lateness figures [ms].

    Returns
    -------
    dict
        ``wakeups``, ``late_p50_ms``, ``late_p99_ms``, ``late_max_ms``,
        ``late_over_1ms_percent``, ``realtime`` (False: the figures include our own
        load), ``window_p99_ms``: the p99 of each ``window_s`` (the last one cut
        short by the stop), and ``windows_from_monotonic_s``: when the first
        window began on the monotonic clock (one clock for every process of the
        machine), so that another process can tell which windows its own events
        fell in; with ``cpu``, also ``window_steal_ms``: the CPU steal of that
        CPU in each window (:func:`cpu_steal_ms`).
    """
    realtime = make_current_thread_realtime(PROBE_PRIORITY)
    whole, window = DurationHistogram(max_s=0.2), DurationHistogram(max_s=0.2)
    windows: list[float] = []
    steals: list[float] = []
    steal_at = cpu_steal_ms(cpu)
    late = 0
    next_t = time.monotonic() + period_s
    first_window_s = next_t
    window_end = next_t + window_s
    while not stop.is_set():
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        lateness = time.monotonic() - next_t
        whole.add(lateness)
        window.add(lateness)
        late += lateness > LATE_S
        # The next tick of the grid (after a stall too: no burst of catch-up wake-ups).
        next_t = next_tick_s(max(time.monotonic(), next_t + period_s), period_s, next_t % period_s)
        if next_t >= window_end:
            windows.append(round(window.percentile_s(99) * 1e3, 2))
            steal_at = _add_steal(steals, steal_at, cpu)
            window = DurationHistogram(max_s=0.2)
            window_end += window_s
    if window.count:  # the last window, cut short by the stop
        windows.append(round(window.percentile_s(99) * 1e3, 2))
        _add_steal(steals, steal_at, cpu)
    n = whole.count
    return {
        "realtime": realtime,
        "wakeups": n,
        "late_p50_ms": round(whole.percentile_s(50) * 1e3, 3) if n else None,
        "late_p99_ms": round(whole.percentile_s(99) * 1e3, 3) if n else None,
        "late_max_ms": round(whole.max_s * 1e3, 2) if n else None,
        "late_over_1ms_percent": round(100.0 * late / n, 3) if n else None,
        "window_s": window_s,
        "window_p99_ms": windows,
        "windows_from_monotonic_s": round(first_window_s, 4),
        **({"window_steal_ms": steals} if steal_at is not None else {}),
    }


def _add_steal(steals: list[float], steal_at: float | None, cpu: int | None) -> float | None:
    """Append the steal since ``steal_at`` to ``steals``; the steal now."""
    now = cpu_steal_ms(cpu)
    if now is not None and steal_at is not None:
        steals.append(round(now - steal_at, 1))
    return now


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.floor_probe", description=__doc__.split("\n\n")[0])
    parser.add_argument("--cpu", type=int, required=True, help="the CPU to probe")
    parser.add_argument("--period-ms", type=float, default=10.0, help="wake-up period [10 ms]")
    parser.add_argument("--duration-s", type=float, default=None, help="stop after this long [until SIGTERM]")
    parser.add_argument("--out", required=True, help="JSON file for the figures")
    args = parser.parse_args(argv)
    pinned = pin_process_to_cpu(args.cpu)
    stop = threading.Event()
    set_on_signals(stop)
    if args.duration_s is not None:
        threading.Timer(args.duration_s, stop.set).start()
    cpu = args.cpu if pinned else None
    result = {"cpu": cpu, "period_ms": args.period_ms, **probe(args.period_ms * 1e-3, stop, cpu=cpu)}
    tmp = f"{args.out}.tmp"
    with open(tmp, "w") as f:
        json.dump(result, f)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
