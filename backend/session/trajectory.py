"""Reference trajectories x_d(t) for a session: hold, step and sine."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """A desired piston path about mid-stroke, in m.

    ``hold`` stays at 0; ``step`` jumps to ``amplitude_m`` at ``step_at_s``;
    ``sine`` is ``amplitude_m * sin(2 pi f t)``.  A sine starts from 0 with zero
    phase so a session never begins with a jump.
    """

    kind: str = "hold"
    amplitude_m: float = 0.0
    frequency_hz: float = 0.0
    step_at_s: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ("hold", "step", "sine"):
            raise ValueError(f"unknown trajectory kind {self.kind!r}")

    def x_d_m(self, t_s: float) -> float:
        """Desired position at ``t_s`` seconds into the session."""
        if self.kind == "hold":
            return 0.0
        if self.kind == "step":
            return self.amplitude_m if t_s >= self.step_at_s else 0.0
        return self.amplitude_m * math.sin(2.0 * math.pi * self.frequency_hz * t_s)
