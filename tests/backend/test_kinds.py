"""The device-kind table: one entry per kind, and the session service asks it instead of branching."""

from pathlib import Path

import pytest

from backend.session.kinds import KINDS, SETTINGS_FIELDS, kind_of, with_settings
from backend.session.errors import SessionError
from backend.session.schemas import CableSettings, KneeAssistSettings, PneumaticGains, SessionCreate
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS

SERVICE = Path(__file__).resolve().parents[2] / "backend" / "session" / "service.py"


def test_every_device_kind_has_one_entry_and_its_settings_field_is_its_own():
    assert set(KINDS) == set(STATE_SCHEMAS) == set(COMMAND_SCHEMAS)
    fields = [k.settings_field for k in KINDS.values()]
    assert sorted(fields) == sorted(SETTINGS_FIELDS)  # no two kinds share a settings field


def test_the_session_service_names_no_kind_it_runs_generically():
    source = SERVICE.read_text()
    for name in ("pneumatic", "knee_exo"):
        assert f'"{name}"' not in source, f"service.py branches on {name!r}: put it in backend/session/kinds/"


def test_an_unknown_kind_is_refused_with_422():
    with pytest.raises(SessionError) as err:
        kind_of({"kind": "treadmill"})
    assert err.value.status == 422 and "treadmill" in err.value.message


def _spec(**settings):
    return SessionCreate(patient_id=1, device_id="d-1", mode="active-assisted", **settings)


def test_settings_of_another_kind_are_refused_and_defaults_filled_where_a_kind_has_them():
    gains = PneumaticGains(K_ad_N_per_m=2000.0, C_ad_N_s_per_m=300.0)
    with pytest.raises(SessionError, match=r"the pneumatic rig takes admittance gains \(not assist\)"):
        with_settings(KINDS["pneumatic"], _spec(gains=gains, assist=KneeAssistSettings()))
    with pytest.raises(SessionError, match="needs admittance gains"):
        with_settings(KINDS["pneumatic"], _spec())
    with pytest.raises(SessionError, match=r"the cable robot takes resist settings \(not gains\)"):
        with_settings(KINDS["cable"], _spec(gains=gains))
    assert with_settings(KINDS["knee_exo"], _spec()).assist == KneeAssistSettings()
    assert with_settings(KINDS["cable"], _spec()).resist == CableSettings()
    assert with_settings(KINDS["pneumatic"], _spec(gains=gains)).gains == gains


@pytest.mark.parametrize("name, settings", [
    ("pneumatic", {"gains": {"K_ad_N_per_m": 2000.0, "C_ad_N_s_per_m": 300.0, "M_ad_kg": 0.0}}),
    ("knee_exo", {"assist": KneeAssistSettings().model_dump(), "design": {"bands": 3}}),
    ("cable", {"resist": CableSettings().model_dump(), "limits": {"f_max_N": 100.0}, "calibration_id": 7}),
])
def test_a_rows_stored_settings_read_back_as_the_session_showed_them(name, settings):
    kind = KINDS[name]
    read = kind.read_stored(kind.stored(settings))
    assert read[kind.settings_field] == settings[kind.settings_field]
    assert set(read) <= set(SETTINGS_FIELDS) | {"calibration_id"}
    if name == "cable":
        assert read["calibration_id"] == 7
