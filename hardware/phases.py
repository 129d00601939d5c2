"""Tick phases for device nodes that share a CPU, so that their periods' work does not collide.

A device node's period starts a chain of work on its CPU, all of it at FIFO
priority: the node reads its plant and publishes the state frame, the session's
worker (pinned beside it, :func:`hardware.realtime.colocated_cpu`) computes the
law and sends the command, the node applies it. That chain takes about half a
millisecond. Two nodes on one CPU whose ticks fall within that time of each
other make one chain wait for the other: FIFO threads of one priority do not
preempt each other. A clinic soak (``python -m bench.clinic_soak``, three nodes
per CPU) showed it: 92-97 % of the frames of the worst sessions that reached
their worker more than 0.8 ms late had a neighbour's tick in the 2.5 ms before
them, where a third to two thirds of all frames did.

Each node therefore ticks on a fixed grid of the machine's monotonic clock,
``t = n * period + phase``, and whoever starts several nodes on one machine
(``rehab run``, the demo deployment, the benches) gives each a phase that keeps
its ticks as far as possible from those of the nodes on its CPU. Two tick trains
of periods ``P1`` and ``P2`` come closest at the distance of their phase
difference to the nearest multiple of ``gcd(P1, P2)`` (over a hyperperiod every
such offset occurs), so the choice needs no simulation: a 16 ms rig and a 10 ms
knee (gcd 2 ms) stay 1 ms apart at best, with the knee on odd milliseconds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = ["PHASE_STEP_S", "tick_distance_s", "choose_phases", "next_tick_s"]

#: Grid of the phases tried [s]: fine beside a chain of about half a millisecond.
PHASE_STEP_S = 1e-4

_US = 1e-6


def _us(t_s: float) -> int:
    return int(round(t_s / _US))


def tick_distance_s(period_a_s: float, phase_a_s: float, period_b_s: float, phase_b_s: float) -> float:
    """Closest approach of two tick trains ``n * period + phase`` [s], over all their ticks.

    Periods and phases are taken to the microsecond.

    Examples
    --------
    >>> round(tick_distance_s(0.016, 0.0, 0.010, 0.001), 6)  # gcd 2 ms: 1 ms is the best
    0.001
    >>> round(tick_distance_s(0.010, 0.001, 0.010, 0.006), 6)
    0.005
    >>> tick_distance_s(0.016, 0.0, 0.010, 0.004)
    0.0
    """
    g = math.gcd(_us(period_a_s), _us(period_b_s))
    d = (_us(phase_b_s) - _us(phase_a_s)) % g
    return min(d, g - d) * _US


def choose_phases(devices: Iterable[tuple[str, int | None, float]], step_s: float = PHASE_STEP_S) -> dict[str, float]:
    """A tick phase for each device, its ticks far from those of the devices on its CPU.

    Parameters
    ----------
    devices : iterable of (name, cpu, period_s)
        In the order they are started; ``cpu`` None (not pinned) counts as one CPU.
    step_s : float
        Grid of the phases tried [s].

    Returns
    -------
    dict
        Name to phase [s], in ``[0, period_s)``. Greedy, in the given order: the first
        device on a CPU gets 0, each next the phase on the grid that maximises its
        closest approach to those already placed there, then the sum of those
        approaches (ties to the smallest phase).

    Examples
    --------
    >>> p = choose_phases([("rig-1", 0, 0.016), ("cable-1", 0, 0.010), ("exo-2", 0, 0.010), ("exo-1", 1, 0.010)])
    >>> {k: round(v * 1e3, 1) for k, v in p.items()}
    {'rig-1': 0.0, 'cable-1': 1.0, 'exo-2': 5.0, 'exo-1': 0.0}
    """
    placed: dict[int | None, list[tuple[float, float]]] = {}
    phases: dict[str, float] = {}
    for name, cpu, period_s in devices:
        others = placed.setdefault(cpu, [])
        best, best_key = 0.0, None
        for k in range(max(1, _us(period_s) // max(1, _us(step_s)))):
            phase = k * step_s
            d = [tick_distance_s(p, ph, period_s, phase) for p, ph in others]
            key = (min(d), sum(d)) if d else (0.0, 0.0)
            if best_key is None or key > best_key:
                best, best_key = phase, key
        phases[name] = round(best, 6)
        others.append((period_s, phases[name]))
    return phases


def next_tick_s(now_s: float, period_s: float, phase_s: float) -> float:
    """The first tick ``n * period_s + phase_s`` at or after ``now_s`` [s].

    Examples
    --------
    >>> round(next_tick_s(100.0034, 0.010, 0.001), 6)
    100.011
    >>> round(next_tick_s(100.001, 0.010, 0.001), 6)
    100.001
    """
    n = math.ceil((now_s - phase_s) / period_s - 1e-9)
    return n * period_s + phase_s
