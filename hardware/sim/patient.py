"""A simple voluntary-force model of the patient (F_L of seed 002, eq. 9)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["VoluntaryForce"]


@dataclass(frozen=True)
class VoluntaryForce:
    """The patient's voluntary force on the foot, positive upward, in N.

    ``kind`` is ``"none"`` (the paper's protocol: subjects are asked not to
    push), ``"constant"`` (a steady push of ``amplitude_N`` after ``onset_s``)
    or ``"sine"`` (a rhythmic effort of ``amplitude_N`` at ``frequency_hz``).
    """

    kind: str = "none"
    amplitude_N: float = 0.0
    frequency_hz: float = 0.0
    onset_s: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("none", "constant", "sine"):
            raise ValueError(f"unknown voluntary-force kind {self.kind!r}")
        if not (math.isfinite(self.amplitude_N) and math.isfinite(self.frequency_hz)):
            raise ValueError("voluntary force parameters must be finite")

    @classmethod
    def parse(cls, text: str) -> "VoluntaryForce":
        """Parse ``none``, ``constant:AMP_N`` or ``sine:AMP_N:FREQ_HZ``."""
        parts = text.split(":")
        if parts[0] == "none":
            return cls()
        if parts[0] == "constant" and len(parts) == 2:
            return cls("constant", float(parts[1]))
        if parts[0] == "sine" and len(parts) == 3:
            return cls("sine", float(parts[1]), float(parts[2]))
        raise ValueError(f"cannot parse voluntary force {text!r}")

    def force_N(self, t_s: float) -> float:
        """The voluntary force at time ``t_s`` since the simulation started."""
        if self.kind == "none" or t_s < self.onset_s:
            return 0.0
        if self.kind == "constant":
            return self.amplitude_N
        return self.amplitude_N * math.sin(2.0 * math.pi * self.frequency_hz * (t_s - self.onset_s))
