"""What the channels of each device kind's state and command frames mean.

A schema names every channel with its unit and the range a receiver accepts.
Ranges are physical plausibility limits (sensor spans, actuator capacity), not
clinical limits: the session narrows those further per patient.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ChannelSpec", "FrameSchema", "STATE_SCHEMAS", "COMMAND_SCHEMAS", "DEVICE_KINDS"]

DEVICE_KINDS = ("pneumatic", "knee_exo", "cable")


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """One float channel: name (with unit suffix), unit and accepted range."""

    name: str
    unit: str
    minimum: float
    maximum: float


@dataclass(frozen=True, slots=True)
class FrameSchema:
    """The ordered channels of one frame kind of one device kind."""

    kind: str
    channels: tuple[ChannelSpec, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def as_dict(self) -> list[dict]:
        return [
            {"name": c.name, "unit": c.unit, "min": c.minimum, "max": c.maximum}
            for c in self.channels
        ]


# Servo-pneumatic rig of seed 002: DSNU-50-250 cylinder, 0-10 bar gauge pressure
# sensors, a 275 mm potentiometer, an S-type load cell.  The potentiometer spans
# +-137.5 mm about mid-stroke; pressures are absolute, so up to 11 bar.
PNEUMATIC_STATE = FrameSchema(
    "pneumatic",
    (
        ChannelSpec("x_m", "m", -0.1375, 0.1375),
        ChannelSpec("v_m_per_s", "m/s", -5.0, 5.0),
        ChannelSpec("force_N", "N", -5000.0, 5000.0),
        ChannelSpec("p1_Pa", "Pa", 0.0, 1.1e6),
        ChannelSpec("p2_Pa", "Pa", 0.0, 1.1e6),
        ChannelSpec("u_applied_N", "N", -20000.0, 20000.0),
    ),
)

# u_c is the controller's output of eq. 31 (it stands for k*x_e, a force); x_c is
# the admittance-shaped position setpoint, sent along for the device's own logs.
PNEUMATIC_COMMAND = FrameSchema(
    "pneumatic",
    (
        ChannelSpec("u_c_N", "N", -20000.0, 20000.0),
        ChannelSpec("x_c_m", "m", -0.125, 0.125),
    ),
)

# SEA knee exoskeleton of seed 000 (hardware.sim.knee_exo.KneeExoMeasurement):
# a 14-bit knee encoder, the spring's linear encoder, the stepper's step count;
# the torques are the simulator's truth (a real device reports NaN-free zeros
# for the ones it cannot measure and says so in its info). Flexion positive.
KNEE_EXO_STATE = FrameSchema(
    "knee_exo",
    (
        ChannelSpec("knee_angle_rad", "rad", -0.5, 2.5),
        ChannelSpec("knee_velocity_rad_s", "rad/s", -30.0, 30.0),
        ChannelSpec("spring_deflection_m", "m", -0.1, 0.1),
        ChannelSpec("motor_position_m", "m", -0.25, 0.1),
        ChannelSpec("x_m_command_m", "m", -0.25, 0.1),
        ChannelSpec("sea_force_N", "N", -5000.0, 5000.0),
        ChannelSpec("sea_torque_N_m", "N m", -500.0, 500.0),
        ChannelSpec("muscle_torque_N_m", "N m", -500.0, 500.0),
        ChannelSpec("motor_torque_N_m", "N m", -10.0, 10.0),
        ChannelSpec("stalled", "", 0.0, 1.0),
        ChannelSpec("safe_state", "", 0.0, 1.0),
    ),
)

# x_m is the carriage setpoint (eq. 34 through the linkage); alpha and beta are
# the gains in use that period, sent along for the device's log and the recording.
KNEE_EXO_COMMAND = FrameSchema(
    "knee_exo",
    (
        ChannelSpec("x_m_command_m", "m", -0.20, 0.05),
        ChannelSpec("alpha", "", -10.0, 10.0),
        ChannelSpec("beta_s", "s", -10.0, 10.0),
    ),
)

# 4-cable 2-DOF leg robot of seed 001 (hardware.sim.cable_robot.CableMeasurement):
# joint encoders, joint torque sensors (tau_net of the previous sample, eq. 13)
# and the tensions the drives applied in the previous sample.
CABLE_STATE = FrameSchema(
    "cable",
    (
        ChannelSpec("t_s", "s", 0.0, 1e7),
        ChannelSpec("theta_hip_rad", "rad", -3.2, 3.2),
        ChannelSpec("theta_knee_rad", "rad", -3.2, 3.2),
        ChannelSpec("omega_hip_rad_per_s", "rad/s", -50.0, 50.0),
        ChannelSpec("omega_knee_rad_per_s", "rad/s", -50.0, 50.0),
        ChannelSpec("tau_net_hip_Nm", "N m", -1000.0, 1000.0),
        ChannelSpec("tau_net_knee_Nm", "N m", -1000.0, 1000.0),
        ChannelSpec("f1_N", "N", 0.0, 500.0),
        ChannelSpec("f2_N", "N", 0.0, 500.0),
        ChannelSpec("f3_N", "N", 0.0, 500.0),
        ChannelSpec("f4_N", "N", 0.0, 500.0),
    ),
)

# The four cable tensions for the next sample (a cable cannot push).
CABLE_COMMAND = FrameSchema(
    "cable",
    tuple(ChannelSpec(f"f{i}_N", "N", 0.0, 200.0) for i in range(1, 5)),
)

STATE_SCHEMAS = {"pneumatic": PNEUMATIC_STATE, "knee_exo": KNEE_EXO_STATE, "cable": CABLE_STATE}
COMMAND_SCHEMAS = {"pneumatic": PNEUMATIC_COMMAND, "knee_exo": KNEE_EXO_COMMAND, "cable": CABLE_COMMAND}
