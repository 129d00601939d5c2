"""The servo-pneumatic rig's session law (seed 002): admittance + inner PD.

Reads the piston position, force and chamber pressures; commands ``u_c``
(eq. 31) and the admittance-shaped setpoint ``x_c``; ends the session when the
measured interaction force exceeds the patient's limit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from backend.session.admittance import AdmittanceController, AdmittanceGains, InnerPdGains
from backend.session.law import LawFault
from backend.session.trajectory import Trajectory
from hardware.plants.pneumatic_cylinder import CylinderGeometry, stiffness_from_pressures
from hardware.protocol.schemas import COMMAND_SCHEMAS

_U_C = COMMAND_SCHEMAS["pneumatic"].channels[0]

__all__ = ["PneumaticAdmittanceSpec", "PneumaticAdmittanceLaw"]


@dataclass(frozen=True)
class PneumaticAdmittanceSpec:
    """Everything the pneumatic law needs (picklable).

    Parameters
    ----------
    gains : AdmittanceGains
    inner_pd : InnerPdGains
    x_c_limits_m : (float, float)
        The setpoint's range: the device stroke narrowed by the patient's limits.
    max_force_N : float
        The patient's interaction-force limit; a larger measured force faults.
    trajectory : Trajectory
    geometry : CylinderGeometry
        For the actuator stiffness of eq. 7 from the measured pressures.
    """

    gains: AdmittanceGains
    inner_pd: InnerPdGains
    x_c_limits_m: tuple[float, float]
    max_force_N: float
    trajectory: Trajectory
    geometry: CylinderGeometry

    kind = "pneumatic"
    channels = ("t_s", "x_d_m", "x_c_m", "x_m", "force_N", "u_c_N", "stiffness_N_per_m")
    viewer_channels = ("t_s", "x_d_m", "x_c_m", "x_m", "force_N")

    def build(self, period_s: float) -> "PneumaticAdmittanceLaw":
        return PneumaticAdmittanceLaw(self, period_s)


class PneumaticAdmittanceLaw:
    """Eqs. 16, 15, 12 and 31 per state frame ``(x, v, F, p1, p2, u_applied)``."""

    def __init__(self, spec: PneumaticAdmittanceSpec, period_s: float):
        self.spec = spec
        self.controller = AdmittanceController(spec.gains, spec.inner_pd, period_s, x_c_limits_m=spec.x_c_limits_m)
        self._half_stroke_m = spec.geometry.stroke_m / 2.0

    def set_gains(self, gains: Mapping[str, float]) -> None:
        self.controller.set_gains(AdmittanceGains(**gains))

    def control(self, values: tuple[float, ...], t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        x_m, _v, force_N, p1_Pa, p2_Pa, _u = values
        if abs(force_N) > self.spec.max_force_N:
            raise LawFault(f"interaction force {force_N:.0f} N beyond the patient's limit {self.spec.max_force_N:.0f} N")
        half = self._half_stroke_m
        # Sensor noise can read a hair past the stroke end; eq. 7 is evaluated inside it.
        k = float(stiffness_from_pressures(p1_Pa, p2_Pa, min(max(x_m, -half), half), self.spec.geometry))
        x_d = self.spec.trajectory.x_d_m(t_s)
        out = self.controller.step(x_d_m=x_d, x_m=x_m, force_N=force_N, stiffness_N_per_m=k)
        if not math.isfinite(out.u_c_N):
            raise LawFault("controller output not finite")
        # Clipped here as the loop would clip it, so the telemetry shows what was sent.
        u_c = min(max(out.u_c_N, _U_C.minimum), _U_C.maximum)
        return (u_c, out.x_c_m), (t_s, x_d, out.x_c_m, x_m, force_N, u_c, k)
