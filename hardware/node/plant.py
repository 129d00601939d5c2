"""The hardware interface a device node drives: a simulator or a real driver.

Kept apart from the node runtime (as ros2_control keeps hardware interfaces
apart from controllers) so a real driver replaces a simulator without touching
the protocol, the watchdog or the e-stop logic.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Protocol

from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS, FrameSchema
from hardware.sim.patient import VoluntaryForce
from hardware.sim.pneumatic_rig import PneumaticRigConfig, PneumaticRigSimulator

__all__ = ["Plant", "SimulatedPneumaticRig", "make_plant"]


class Plant(Protocol):
    """What a device node needs from its hardware (simulated or real)."""

    kind: str
    state_schema: FrameSchema
    command_schema: FrameSchema

    def info(self) -> dict: ...

    def read(self) -> tuple[float, ...]: ...

    def write(self, command: tuple[float, ...] | None) -> None:
        """Apply a command's values, or ``None`` for the safe state."""

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` of physical time pass (a no-op for real hardware)."""


class SimulatedPneumaticRig:
    """The servo-pneumatic rig of seed 002 as a :class:`Plant`."""

    kind = "pneumatic"
    state_schema = STATE_SCHEMAS["pneumatic"]
    command_schema = COMMAND_SCHEMAS["pneumatic"]

    def __init__(self, config: PneumaticRigConfig, patient: VoluntaryForce | None = None):
        self.sim = PneumaticRigSimulator(config, patient)
        self.config = config

    def info(self) -> dict:
        c = self.config
        params = {k: v for k, v in asdict(c).items() if k != "geometry"}
        params["geometry"] = asdict(c.geometry)
        half = c.geometry.stroke_m / 2.0
        return {
            "kind": self.kind,
            "firmware": "sim-pneumatic-1",
            "simulated": True,
            "period_s": c.period_s,
            "parameters": params,
            "patient_model": asdict(self.sim.patient),
            "hard_limits": {
                "x_m": [-half, half],
                "force_N": [-1100.0, 1100.0],
                "u_c_N": [-20000.0, 20000.0],
            },
        }

    def read(self) -> tuple[float, ...]:
        return self.sim.measure()

    def write(self, command: tuple[float, ...] | None) -> None:
        self.sim.apply(None if command is None else command[0])

    def advance(self, duration_s: float) -> None:
        self.sim.advance(duration_s)


def make_plant(kind: str, *, period_s: float, profile: dict | None = None, patient: str = "none", seed: int = 0) -> Plant:
    """Build the simulated plant of a device kind.

    Parameters
    ----------
    kind : str
        Only ``"pneumatic"`` has a simulator so far.
    period_s : float
        Control period (the PWM period for the pneumatic rig).
    profile : dict, optional
        A rig profile (``hardware/profiles``) [seed-002].
    patient : str
        Voluntary-force model, see :meth:`VoluntaryForce.parse`.
    """
    if kind != "pneumatic":
        raise ValueError(f"no simulator for device kind {kind!r} yet")
    config = PneumaticRigConfig.from_profile(profile or "seed-002", period_s=period_s, seed=seed)
    return SimulatedPneumaticRig(config, VoluntaryForce.parse(patient))
