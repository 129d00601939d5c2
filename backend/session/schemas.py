"""API schemas of sessions.  Validation here is the first line: NaN, infinities
and negative gains never reach a controller (pydantic answers 422)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator

from backend.ids import BodyId

__all__ = [
    "RecordingInfo",
    "PneumaticGains",
    "TrajectorySpec",
    "KneeAssistSettings",
    "KneeAssistChange",
    "GainsChange",
    "CableSettings",
    "SessionCreate",
    "SessionRead",
    "SessionStats",
    "DeviceFlags",
]

Mode = Literal["passive", "active-assisted", "active-resistive"]
# What a session can be: a mode a client asks for, the cable robot's calibration
# manoeuvre (started by POST /api/patients/{id}/cable-calibrations, never by POST /api/sessions),
# the knee exoskeleton's EMG reference trial (POST /api/patients/{id}/emg-references), or one
# configuration of the rig's identification run (POST /api/patients/{id}/identifications/device-run).
SessionMode = Literal["passive", "active-assisted", "active-resistive", "calibration", "emg-reference", "identification"]


class PneumaticGains(BaseModel):
    """Admittance gains of seed 002 eq. 14 (M_ad s^2 + C_ad s + K_ad)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    K_ad_N_per_m: float = Field(ge=0, le=1e7)
    C_ad_N_s_per_m: float = Field(ge=0, le=1e6)
    M_ad_kg: float = Field(default=0.0, ge=0, le=1e4)

    @model_validator(mode="after")
    def _not_all_zero(self) -> "PneumaticGains":
        if self.K_ad_N_per_m == 0 and self.C_ad_N_s_per_m == 0 and self.M_ad_kg == 0:
            raise ValueError("at least one of K_ad, C_ad, M_ad must be positive")
        return self


class TrajectorySpec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    kind: Literal["hold", "step", "sine"] = "hold"
    amplitude_m: float = Field(default=0.0, ge=-0.1, le=0.1)
    frequency_hz: float = Field(default=0.0, ge=0, le=5.0)


class KneeAssistSettings(BaseModel):
    """Settings of a knee-exoskeleton session (seed 000).

    Active-assisted: the fuzzy OFAC schedule is designed at start for the
    patient over ``[0, w_f]`` with comfort bound ``delta``. Active-resistive:
    the fixed gains ``alpha <= 1``, ``beta <= 0`` (checked against the stability
    bounds). Passive: the knee follows ``mean + A sin(w t)``.

    ``assist_scale`` scales the designed assistance about the unassisted
    point (1: the design, 0: none); it and ``delta`` are what a running
    active-assisted session may change (:class:`KneeAssistChange`).
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    w_f_rad_s: float = Field(default=10.0, gt=0, le=40.0)
    delta: float = Field(default=0.3, gt=0, lt=1.0)
    assist_scale: float = Field(default=1.0, ge=0, le=2.0)
    alpha: float = Field(default=0.9, ge=-5.0, le=5.0)
    beta_s: float = Field(default=-0.01, ge=-1.0, le=1.0)
    frequency_rad_s: float = Field(default=1.0, ge=0, le=10.0)
    amplitude_rad: float = Field(default=0.3, ge=0, le=1.2)
    mean_rad: float = Field(default=0.35, ge=0, le=1.5)


class KneeAssistChange(BaseModel):
    """A live change of a knee session's assistance (``PATCH /api/sessions/{id}/gains``).

    Either or both: ``assist_scale`` (the designed assistance scaled about the
    unassisted point) and ``delta`` (the comfort bound the schedule is designed
    again for). What is left out keeps its value. Checked against eq. 36 per
    band before the law takes it.
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    assist_scale: float | None = Field(default=None, ge=0, le=2.0)
    # The design's own range: its phase sector is convex below 0.5.
    delta: float | None = Field(default=None, gt=0, lt=0.5)

    @model_validator(mode="after")
    def _something(self) -> "KneeAssistChange":
        if self.assist_scale is None and self.delta is None:
            raise ValueError("give assist_scale, delta or both")
        return self


def _gains_kind(body: Any) -> str:
    # By the keys sent: the rig's gains name K_ad/C_ad/M_ad, a knee change its own two.
    keys = body.keys() if isinstance(body, dict) else vars(body) if isinstance(body, BaseModel) else ()
    return "knee" if set(keys) & {"assist_scale", "delta"} else "rig"


#: The body of a live gain change: the pneumatic rig's admittance gains or a knee assistance change.
GainsChange = Annotated[
    Union[Annotated[PneumaticGains, Tag("rig")], Annotated[KneeAssistChange, Tag("knee")]],
    Discriminator(_gains_kind),
]


class CableSettings(BaseModel):
    """Settings of a cable-robot session (seed 001; defaults: eq. 41 and Table 4).

    ``alpha`` and ``K_tau`` set the resistance (or assistance): the share of
    torque versus position opposition and the torque gain. ``M_d``, ``C_d`` and
    ``K_d`` are the desired impedance of eqs. 21-25, the same for both joints.
    The force limits are narrowed to the robot's and the patient's; a range of
    motion, if given, must lie inside the patient's (otherwise it is theirs).
    ``lag_compensation`` is what the law's torque term acts on: ``"none"`` (the
    paper) eq. 14's patient-torque estimate, which is one sample late, or
    ``"predict"`` its one-step linear prediction (``backend.resist.controller``).
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    alpha: float = Field(default=0.8, ge=0, le=1)
    K_tau: float = Field(default=0.8, ge=0, le=5)
    N_d: int = Field(default=2, ge=1, le=50)
    M_d_Nms2_per_rad: float = Field(default=1.0, gt=0, le=100)
    C_d_Nms_per_rad: float = Field(default=12.0, gt=0, le=1000)
    K_d_Nm_per_rad: float = Field(default=25.0, ge=0, le=1000)
    f_min_N: float = Field(default=0.1, ge=0, le=1000)
    f_max_N: float = Field(default=100.0, gt=0, le=1000)
    df_max_N: float = Field(default=2.0, gt=0, le=1000)
    hip_rom_deg: tuple[float, float] | None = None
    knee_rom_deg: tuple[float, float] | None = None
    lag_compensation: Literal["none", "predict"] = "none"

    @model_validator(mode="after")
    def _ranges_ordered(self) -> "CableSettings":
        for name in ("hip_rom_deg", "knee_rom_deg"):
            r = getattr(self, name)
            if r is not None and not -180.0 <= r[0] < r[1] <= 180.0:
                raise ValueError(f"{name} must be [low, high] with -180 <= low < high <= 180 deg, got {list(r)}")
        return self


class SessionCreate(BaseModel):
    """A session on any device kind: ``gains`` and ``trajectory`` for the pneumatic
    rig, ``assist`` for the knee exoskeleton, ``resist`` for the cable robot."""

    model_config = ConfigDict(extra="forbid")

    patient_id: BodyId
    device_id: str = Field(min_length=1, max_length=64)
    mode: Mode
    gains: PneumaticGains | None = None
    trajectory: TrajectorySpec = TrajectorySpec()
    assist: KneeAssistSettings | None = None
    resist: CableSettings | None = None


class SessionStats(BaseModel):
    frames: int
    commands: int
    missed_deadlines: int
    late_commands: int = 0  # of the missed deadlines: commands sent after the command window
    u_c_clipped: int
    period_error_p50_s: float | None
    period_error_p99_s: float | None
    period_error_max_s: float | None
    command_latency_p99_s: float | None
    rejected: dict[str, int]


class DeviceFlags(BaseModel):
    safe_state: bool
    estop_latched: bool
    watchdog_tripped: bool


class RecordingInfo(BaseModel):
    available: bool
    duration_s: float | None


class SessionRead(BaseModel):
    id: str
    patient_id: int
    therapist_id: int
    device_id: str
    mode: SessionMode
    state: str
    device_kind: str = "pneumatic"
    gains: PneumaticGains | None
    trajectory: TrajectorySpec
    assist: KneeAssistSettings | None = None
    resist: CableSettings | None = None
    # Cable robot: the patient's tau_m calibration this session uses (None: not calibrated, tau_m_hat = 0).
    calibration_id: int | None = None
    period_s: float
    started_at: datetime
    stopped_at: datetime | None
    stop_reason: str | None
    realtime: bool  # the loop thread runs with a real-time (SCHED_FIFO) priority
    stats: SessionStats
    device_flags: DeviceFlags
    recording: RecordingInfo
