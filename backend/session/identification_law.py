"""The pneumatic rig's identification law (seed 003): a designed random force, played and guarded.

Each control period the law sends the next value of the designed excitation as
a force reference (``CommandFlags.FORCE``: the device's inner force loop tracks
it through the valves). It reads the foot displacement and the load cell of
the state frame and ends the session (a fault: the device then falls to its
safe state, no force) when the displacement leaves the safe band or the
measured force the patient's limit. After the excitation it sends zero force
until the supervisor ends the session.

The recording, not the law, is the data: the fit reads the device's 1 kHz
samples (``samples`` key) from the session's MCAP file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from backend.session.law import LawFault
from hardware.protocol.frames import CommandFlags

__all__ = ["IdentificationForceSpec", "IdentificationForceLaw"]


@dataclass(frozen=True)
class IdentificationForceSpec:
    """Everything the law needs (picklable).

    Parameters
    ----------
    force_N : tuple of float
        The force reference, one value per control period (N, positive up).
    limit_m : float
        Safe band of the foot displacement; beyond it the session faults.
    max_force_N : float
        The patient's interaction-force limit on the measured force.
    """

    force_N: tuple[float, ...]
    limit_m: float
    max_force_N: float

    kind = "pneumatic"
    channels = ("t_s", "force_ref_N", "force_N", "x_m")
    viewer_channels = ("t_s", "force_ref_N", "force_N", "x_m")

    def build(self, period_s: float) -> "IdentificationForceLaw":
        return IdentificationForceLaw(self, period_s)


class IdentificationForceLaw:
    """Plays the excitation per state frame ``(x, v, F, p1, p2, u_applied)``.

    Examples
    --------
    >>> law = IdentificationForceSpec((1.0, 2.0), limit_m=0.02, max_force_N=100.0).build(0.016)
    >>> law.control((0.0, 0.0, 0.5, 2e5, 2e5, 0.0), 0.016)[0]
    (2.0, 0.0)
    >>> law.control((0.0, 0.0, 0.5, 2e5, 2e5, 0.0), 1.0)[0]
    (0.0, 0.0)
    >>> law.control((0.03, 0.0, 0.5, 2e5, 2e5, 0.0), 1.0)
    Traceback (most recent call last):
    ...
    backend.session.law.LawFault: foot displacement 30.0 mm beyond the safe band of 20 mm: excitation stopped
    """

    command_flags = int(CommandFlags.FORCE)

    def __init__(self, spec: IdentificationForceSpec, period_s: float):
        self.spec = spec
        self.period_s = period_s

    def set_gains(self, gains: Mapping[str, float]) -> None:
        raise ValueError("an identification session takes no gain change")

    def control(self, values: tuple[float, ...], t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        x_m, _v, force_N, _p1, _p2, _u = values
        if abs(x_m) > self.spec.limit_m:
            raise LawFault(f"foot displacement {x_m * 1e3:.1f} mm beyond the safe band of "
                           f"{self.spec.limit_m * 1e3:.0f} mm: excitation stopped")
        if abs(force_N) > self.spec.max_force_N:
            raise LawFault(f"force {force_N:.0f} N beyond the patient's limit {self.spec.max_force_N:.0f} N: excitation stopped")
        k = int(round(t_s / self.period_s))
        ref = self.spec.force_N[k] if 0 <= k < len(self.spec.force_N) else 0.0
        return (ref, 0.0), (t_s, ref, force_N, x_m)
