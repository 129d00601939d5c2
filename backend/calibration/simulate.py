"""The calibration manoeuvre on the in-process simulator, as a device node would record it.

For the CLI (``rehab calibration simulate``) and the tests: the frames a cable
robot's node publishes (sequence numbers, flags, ``CABLE_STATE`` values), with
a few idle frames before and after the commanded manoeuvre, and the
simulator's true tau_m, so the fit can be checked against the truth the way a
real device never allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.resist.calibration import CALIBRATION_MOTION
from backend.resist.controller import CableController, ControllerConfig
from backend.resist.impedance import ImpedanceGains
from hardware.plants.cable_leg import InnateTorqueModel, innate_torque
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator

__all__ = ["SimulatedFrames", "simulate_manoeuvre", "true_innate_torque"]

_COMMAND_ACTIVE, _SAFE_STATE = 8, 1  # hardware.protocol.frames.StateFlags


@dataclass(frozen=True)
class SimulatedFrames:
    """State frames of a simulated manoeuvre (as :func:`~backend.calibration.analysis.samples_from_frames` takes them).

    ``true_tau_m_Nm[k]`` is the simulator's tau_m during frame k's period (its eq. 19
    model times ``1 + eps``, the paper's 5 % tolerance).
    """

    seq: np.ndarray
    flags: np.ndarray
    values: np.ndarray
    true_tau_m_Nm: np.ndarray
    period_s: float


def simulate_manoeuvre(*, seed: int = 0, effort: bool = False, duration_s: float = 20.0, idle_frames: int = 5,
                       period_s: float = 0.01) -> SimulatedFrames:
    """Run :data:`~backend.resist.calibration.CALIBRATION_MOTION` passively (eq. 44) on the simulator.

    Parameters
    ----------
    seed : int
        The simulator's random seed (the 5 % tolerance, the patient's effort).
    effort : bool
        The patient works (eqs. 46-49) instead of relaxing: what a calibration
        without the relax hint would record.
    duration_s : float
        Commanded length of the manoeuvre.
    idle_frames : int
        Safe-state frames before and after (a node publishes them too).

    Examples
    --------
    >>> f = simulate_manoeuvre(duration_s=0.05, idle_frames=1)
    >>> f.values.shape, f.flags.tolist()
    ((7, 11), [1, 1, 8, 8, 8, 8, 8])
    """
    sim = CableRobotSimulator(CableRobotConfig(seed=seed, period_s=period_s))
    ctrl = CableController(ControllerConfig(gains=ImpedanceGains.passive(), reference=CALIBRATION_MOTION, period_s=period_s))
    n = round(duration_s / period_s)
    plan = [False] * idle_frames + [True] * n + [False] * idle_frames
    seq, flags, values, truth = [], [], [], []
    commanded_before = False
    for k, commanded in enumerate(plan):
        m = sim.measure()
        seq.append(k)
        # A frame's COMMAND_ACTIVE says the period before it was commanded (hardware/node/runtime.py).
        flags.append(_COMMAND_ACTIVE if commanded_before else _SAFE_STATE)
        values.append(tuple(m))
        if commanded and not commanded_before and effort:
            sim.start_patient_effort()  # as the node's effort patient does on a session's first command
        sim.apply(ctrl.step(m).forces_N if commanded else None)
        sim.advance(period_s)
        truth.append(sim.truth["tau_m"])
        commanded_before = commanded
    return SimulatedFrames(np.array(seq), np.array(flags), np.array(values), np.array(truth), period_s)


def true_innate_torque(theta_rad, omega_rad_per_s, model: InnateTorqueModel | None = None) -> np.ndarray:
    """The simulated patient's eq. 19 model (no tolerance) at logged states, shape (n, 2)."""
    model = model or InnateTorqueModel()
    return np.array([innate_torque(t, w, model) for t, w in zip(theta_rad, omega_rad_per_s)]).reshape(-1, 2)
