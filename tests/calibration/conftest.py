"""A relaxed (and an effortful) calibration manoeuvre on the in-process simulator,
as the state frames a device node would publish, shared by the tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from backend.resist.calibration import CALIBRATION_MOTION
from backend.resist.controller import CableController, ControllerConfig
from backend.resist.impedance import ImpedanceGains
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator

COMMAND_ACTIVE, SAFE_STATE = 8, 1


@dataclass
class Frames:
    seq: np.ndarray
    flags: np.ndarray
    values: np.ndarray
    true_tau_m: np.ndarray  # the simulator's tau_m at each frame's period (with the 5 % tolerance)


def run_manoeuvre(*, seed: int, effort: bool, duration_s: float = 20.0, idle_frames: int = 5) -> Frames:
    """Frames as a node publishes them: a few idle (safe-state) frames, the commanded
    manoeuvre, then idle again; flags say whether the previous period was commanded."""
    sim = CableRobotSimulator(CableRobotConfig(seed=seed))
    ctrl = CableController(ControllerConfig(gains=ImpedanceGains.passive(), reference=CALIBRATION_MOTION))
    n = round(duration_s / 0.01)
    plan = [False] * idle_frames + [True] * n + [False] * idle_frames
    seq, flags, values, truth = [], [], [], []
    commanded_before = False
    for k, commanded in enumerate(plan):
        m = sim.measure()
        seq.append(1000 + k)
        flags.append(COMMAND_ACTIVE if commanded_before else SAFE_STATE)
        values.append(tuple(m))
        if commanded and not commanded_before and effort:
            sim.start_patient_effort()
        command = ctrl.step(m).forces_N if commanded else None
        sim.apply(command)
        sim.advance(0.01)
        truth.append(sim.truth["tau_m"])
        commanded_before = commanded
    return Frames(np.array(seq), np.array(flags), np.array(values), np.array(truth))


@pytest.fixture(scope="session")
def relaxed_frames() -> Frames:
    return run_manoeuvre(seed=11, effort=False)


@pytest.fixture(scope="session")
def effort_frames() -> Frames:
    return run_manoeuvre(seed=11, effort=True)
