"""API schemas of patients.  Ranges are physiological plausibility, not norms."""

from __future__ import annotations

from datetime import date, datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from backend.ids import BodyId

__all__ = [
    "DEVICE_ENVELOPE",
    "Limits",
    "Segment",
    "Anthropometrics",
    "AnthropometricsUpdate",
    "PatientCreate",
    "PatientUpdate",
    "PatientSummary",
    "PatientRead",
    "Assignments",
    "TimelineItem",
    "default_limits",
]

Sex = Literal["female", "male", "other"]

# The widest any device of the console allows: patient limits may only narrow
# these (the pneumatic rig's stroke and force; seed 002).
DEVICE_ENVELOPE = {"stroke_m": (-0.125, 0.125), "max_interaction_force_N": 1100.0, "max_joint_torque_Nm": 150.0}


def _range(lo: float, hi: float, name: str) -> tuple[float, float]:
    if lo > hi:
        raise ValueError(f"{name}: minimum {lo} is above maximum {hi}")
    return lo, hi


class RangeOfMotion(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    hip: tuple[float, float] = Field(description="deg, extension negative")
    knee: tuple[float, float] = Field(description="deg, flexion positive")
    ankle: tuple[float, float] = Field(description="deg, plantarflexion negative")

    @model_validator(mode="after")
    def _ordered(self) -> "RangeOfMotion":
        for joint in ("hip", "knee", "ankle"):
            lo, hi = getattr(self, joint)
            _range(lo, hi, f"rom_deg.{joint}")
            if lo < -180 or hi > 180:
                raise ValueError(f"rom_deg.{joint} must lie within -180..180 deg")
        return self


class Limits(BaseModel):
    """Clinical limits of one patient; they only ever narrow the devices' own."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    rom_deg: RangeOfMotion
    max_interaction_force_N: float = Field(gt=0)
    max_joint_torque_Nm: float = Field(gt=0)
    pain_threshold: float = Field(ge=0, le=10, description="0-10 numeric rating scale")
    stroke_m: tuple[float, float] = Field(description="allowed piston range of the pneumatic rig, m")

    @model_validator(mode="after")
    def _within_devices(self) -> "Limits":
        lo, hi = _range(*self.stroke_m, "stroke_m")
        dlo, dhi = DEVICE_ENVELOPE["stroke_m"]
        if lo < dlo or hi > dhi:
            raise ValueError(f"stroke_m must lie within the device's {dlo}..{dhi} m")
        if self.max_interaction_force_N > DEVICE_ENVELOPE["max_interaction_force_N"]:
            raise ValueError(f"max_interaction_force_N cannot exceed the device's {DEVICE_ENVELOPE['max_interaction_force_N']} N")
        if self.max_joint_torque_Nm > DEVICE_ENVELOPE["max_joint_torque_Nm"]:
            raise ValueError(f"max_joint_torque_Nm cannot exceed {DEVICE_ENVELOPE['max_joint_torque_Nm']} N m")
        return self


def default_limits() -> dict:
    """Conservative defaults for a new patient (normal adult ROM, gentle forces)."""
    return {
        "rom_deg": {"hip": [-20.0, 120.0], "knee": [0.0, 135.0], "ankle": [-50.0, 20.0]},
        "max_interaction_force_N": 300.0,
        "max_joint_torque_Nm": 60.0,
        "pain_threshold": 5.0,
        "stroke_m": [-0.1, 0.1],
    }


class Segment(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    length_m: float = Field(gt=0, le=1.5)
    mass_kg: float = Field(gt=0, le=60)
    com_ratio: float = Field(gt=0, lt=1)


class Anthropometrics(BaseModel):
    source: str
    segments: dict[Literal["thigh", "shank", "foot"], Segment]


class AnthropometricsUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    segments: dict[Literal["thigh", "shank", "foot"], Segment]

    @field_validator("segments")
    @classmethod
    def _all_three(cls, value):
        if set(value) != {"thigh", "shank", "foot"}:
            raise ValueError("give thigh, shank and foot")
        return value


class _Demographics(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @field_validator("birth_date", check_fields=False)
    @classmethod
    def _not_future(cls, value):
        if value is not None and value > date.today():
            raise ValueError("birth date is in the future")
        if value is not None and value.year < 1900:
            raise ValueError("birth date before 1900")
        return value


class PatientCreate(_Demographics):
    name: str = Field(min_length=1, max_length=200)
    birth_date: date
    sex: Sex
    height_m: float = Field(ge=0.5, le=2.5)
    mass_kg: float = Field(ge=10, le=300)
    notes: str = Field(default="", max_length=10000)


class PatientUpdate(_Demographics):
    name: str | None = Field(default=None, min_length=1, max_length=200)
    birth_date: date | None = None
    sex: Sex | None = None
    height_m: float | None = Field(default=None, ge=0.5, le=2.5)
    mass_kg: float | None = Field(default=None, ge=10, le=300)
    notes: str | None = Field(default=None, max_length=10000)


class PatientSummary(BaseModel):
    id: int
    name: str
    birth_date: date
    sex: Sex
    therapist_ids: list[int]
    updated_at: datetime


class PatientRead(PatientSummary):
    height_m: float
    mass_kg: float
    notes: str
    viewer_ids: list[int]
    anthropometrics: Anthropometrics
    limits: Limits


class Assignments(BaseModel):
    model_config = ConfigDict(extra="forbid")

    therapist_ids: list[BodyId] = Field(default_factory=list, max_length=100)
    viewer_ids: list[BodyId] = Field(default_factory=list, max_length=100)


class TimelineItem(BaseModel):
    kind: Literal["session", "identification", "created", "limits_changed"]
    at: datetime
    title: str
    session_id: str | None = None
    identification_id: int | None = None
