"""Tick phases of device nodes that share a CPU (hardware.phases): chosen apart, and kept.

The node's test reads its ticks from its own plant's clock readings (the
monotonic time at each ``read``), not from frames seen by the test.
"""

from __future__ import annotations

import math
import random
import statistics
import time

import pytest

from hardware.node import cli
from hardware.node.cli import DEFAULT_PERIODS_S, placement_args
from hardware.node.plant import make_plant
from hardware.node.runtime import DeviceNode
from hardware.phases import choose_phases, next_tick_s, tick_distance_s
from hardware.profiles import load_rig_profile
from hardware.zenoh_config import make_config
from tests.conftest import free_port


def _brute_force_distance_s(pa_us: int, fa_us: int, pb_us: int, fb_us: int) -> float:
    hyper = pa_us * pb_us // math.gcd(pa_us, pb_us)
    a = [fa_us + k * pa_us for k in range(hyper // pa_us)]
    b = [fb_us + k * pb_us for k in range(hyper // pb_us)]
    # Circular over the hyperperiod: both trains repeat with it.
    return min(min((x - y) % hyper, (y - x) % hyper) for x in a for y in b) * 1e-6


def test_the_closest_approach_of_two_tick_trains_is_the_phase_difference_to_the_nearest_gcd_multiple():
    rng = random.Random(7)
    for _ in range(200):
        pa, pb = rng.choice((4000, 10000, 16000, 12000, 1000)), rng.choice((10000, 16000, 6000, 2500))
        fa, fb = rng.randrange(pa), rng.randrange(pb)
        assert math.isclose(tick_distance_s(pa * 1e-6, fa * 1e-6, pb * 1e-6, fb * 1e-6),
                            _brute_force_distance_s(pa, fa, pb, fb), abs_tol=1e-9), (pa, fa, pb, fb)


def test_the_nodes_of_a_clinic_day_tick_apart_on_each_cpu():
    # The soak's six devices (bench.clinic_soak) on a 2-CPU machine, as placement_args spreads them.
    devices = [("pneumatic", "rig-1"), ("knee_exo", "exo-1"), ("cable", "cable-1"),
               ("pneumatic", "rig-2"), ("knee_exo", "exo-2"), ("cable", "cable-2")]
    cpus = [i % 2 for i in range(len(devices))]
    phases = choose_phases([(name, cpu, DEFAULT_PERIODS_S[kind]) for (kind, name), cpu in zip(devices, cpus)])
    for cpu in (0, 1):
        here = [(DEFAULT_PERIODS_S[kind], phases[name]) for ((kind, name), c) in zip(devices, cpus) if c == cpu]
        gaps = [tick_distance_s(*a, *b) for i, a in enumerate(here) for b in here[i + 1:]]
        # 16 ms against 10 ms: gcd 2 ms, so 1 ms is the best there is; the two 10 ms nodes 4 ms apart.
        assert min(gaps) >= 0.001 - 1e-9, (cpu, here)
        assert sorted(round(g, 6) for g in gaps) == [0.001, 0.001, 0.004], (cpu, here)
    # The first node alone on a CPU starts the grid; two of one period sit half a period apart.
    assert choose_phases([("a", 0, 0.010), ("b", 0, 0.010)]) == {"a": 0.0, "b": 0.005}
    assert choose_phases([("a", None, 0.010), ("b", None, 0.016)]) == {"a": 0.0, "b": 0.001}


def test_placement_args_give_every_node_a_cpu_and_a_phase_within_its_period():
    devices = [("pneumatic", "rig-1"), ("knee_exo", "exo-1"), ("cable", "cable-1")]
    for (kind, _), args in zip(devices, placement_args(devices)):
        assert args[0] == "--cpu" and args[2] == "--phase-ms"
        assert 0.0 <= float(args[3]) < DEFAULT_PERIODS_S[kind] * 1e3


def test_next_tick_is_on_the_grid_and_not_before_now():
    for now in (0.0, 0.0049, 0.005, 123.45678, 9999.99999):
        t = next_tick_s(now, 0.010, 0.005)
        assert now - 1e-9 <= t < now + 0.010
        assert abs(((t - 0.005) / 0.010) - round((t - 0.005) / 0.010)) < 1e-6


class _ClockedPlant:
    """A rig's plant that notes the monotonic time of each ``read`` (the start of a
    tick) and stalls once, inside one read, for ``stall_s``."""

    def __init__(self, plant, stall_at: int, stall_s: float):
        self._plant, self._stall_at, self._stall_s = plant, stall_at, stall_s
        self.reads: list[float] = []

    def read(self):
        self.reads.append(time.monotonic())
        if len(self.reads) == self._stall_at:
            time.sleep(self._stall_s)  # the whole node stops, as a VM's stall does
        return self._plant.read()

    def __getattr__(self, name):
        return getattr(self._plant, name)


def _median_offset_s(times: list[float], period_s: float, phase_s: float) -> float:
    """Median signed offset of ``times`` from the grid ``n * period_s + phase_s`` [s]."""
    offsets = [((t - phase_s + period_s / 2) % period_s) - period_s / 2 for t in times]
    return statistics.median(offsets)


def test_a_node_ticks_at_its_phase_and_keeps_it_through_a_stall():
    period_s, phase_s = 0.016, 0.0053
    plant = _ClockedPlant(make_plant("pneumatic", period_s=period_s, profile=load_rig_profile("seed-002")),
                          stall_at=60, stall_s=0.041)
    node = DeviceNode(plant, device_id="rig-1", site=f"ph{free_port()}", zenoh_config=make_config(mode="peer"),
                      phase_s=phase_s, watchdog_s=0.096)
    assert node.phase_s == phase_s
    node.start()
    try:
        deadline = time.monotonic() + 30.0
        while len(plant.reads) < 140:
            assert time.monotonic() < deadline, len(plant.reads)
            time.sleep(0.05)
    finally:
        node.stop()
    before, after = plant.reads[5:59], plant.reads[65:140]
    # On the grid before the stall, and on the same grid after it (41 ms is 2.6 periods: a
    # node that restarted its clock from the stall's end would sit about 9 ms off it).
    assert abs(_median_offset_s(before, period_s, phase_s)) < 0.0015
    assert abs(_median_offset_s(after, period_s, phase_s)) < 0.0015
    assert node.status.overruns >= 1


def test_a_phase_outside_the_period_is_refused_with_a_clear_message():
    with pytest.raises(SystemExit, match=r"rehab device: phase 0.012 s outside \[0, 0.01\) s"):
        cli.main(["--kind", "cable", "--id", "cable-9", "--cpu", "none", "--phase-ms", "12"])
