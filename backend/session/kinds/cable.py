"""The 4-cable leg robot (seed 001): estimation, impedance law and exact force distribution."""

from __future__ import annotations

from backend.session.cable_law import cable_law_spec
from backend.session.errors import SessionError
from backend.session.kinds.base import DeviceKind, KindContext
from backend.session.schemas import CableSettings, SessionCreate

__all__ = ["KIND", "law_limits"]


def law_limits(law) -> dict:
    """The limits a cable law runs with, as kept in the recording's metadata."""
    lim = law.limits
    return {"f_min_N": lim.f_min_N, "f_max_N": lim.f_max_N, "df_max_N": lim.df_max_N,
            "rom_rad": [list(r) for r in law.rom_rad], "max_torque_Nm": law.max_torque_Nm}


def build(ctx: KindContext, spec: SessionCreate, *, info: dict, patient_limits: dict, patient_leg: dict | None):
    """Estimation + impedance law + exact force distribution; limits narrowed to
    the robot's and the patient's, every check before any motion."""
    calibration = None
    if spec.mode != "passive":  # the active modes estimate tau_p = tau_hat - tau_m_hat (eq. 18)
        from backend.calibration.service import latest_fit

        with ctx.database.session() as db:
            calibration = latest_fit(db, patient_id=spec.patient_id)
    try:
        law = cable_law_spec(mode=spec.mode, settings=spec.resist, device_info=info, patient_limits=patient_limits,
                             innate_fit=calibration["fit"] if calibration else None)
    except ValueError as exc:  # GainError, LimitsError, GeometryError, ConfigError, a malformed stored fit
        raise SessionError(422, str(exc)) from None
    settings = {
        "resist": spec.resist.model_dump(),
        "limits": law_limits(law),
        "calibration_id": calibration["id"] if calibration else None,
    }
    return law, settings


KIND = DeviceKind(
    name="cable",
    label="the cable robot",
    settings_field="resist",
    settings_model=CableSettings,
    settings_noun="resist settings",
    default_settings=True,
    build=build,
    stored=lambda settings: {"resist": settings["resist"], "limits": settings["limits"],
                             "calibration_id": settings.get("calibration_id")},
    read_stored=lambda column: {"resist": (column or {}).get("resist"),
                                "calibration_id": (column or {}).get("calibration_id")},
)
