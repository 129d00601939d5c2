"""The session laws of the knee exoskeleton and the cable robot, without Zenoh:
rows match their channels, and the patient's limits fault the session."""

from __future__ import annotations

import math

import pytest

from backend.patient.schemas import default_limits
from backend.session.cable_law import cable_law_spec
from backend.session.knee_law import knee_law_spec
from backend.session.law import LawFault
from backend.session.schemas import CableSettings, KneeAssistSettings
from hardware.node.plant import make_plant
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS


def _run(law, plant, period_s: float, n: int):
    for i in range(n):
        values = plant.read()
        command, row = law.control(values, i * period_s)
        plant.write(command)
        plant.advance(period_s)
    return command, row


@pytest.mark.parametrize("mode", ["active-assisted", "active-resistive", "passive"])
def test_knee_law_commands_within_the_schema_and_rows_match_channels(mode):
    plant = make_plant("knee_exo", period_s=0.01)
    spec, _summary = knee_law_spec(mode=mode, settings=KneeAssistSettings(), device_info=plant.info(), patient_limits=default_limits())
    command, row = _run(spec.build(0.01), plant, 0.01, 300)
    assert len(row) == len(spec.channels) and all(math.isfinite(v) for v in row)
    for value, channel in zip(command, COMMAND_SCHEMAS["knee_exo"].channels):
        assert channel.minimum <= value <= channel.maximum


def test_knee_law_faults_outside_the_patients_range_of_motion():
    plant = make_plant("knee_exo", period_s=0.01)
    limits = default_limits() | {"rom_deg": {"hip": [-20.0, 120.0], "knee": [0.0, 30.0], "ankle": [-50.0, 20.0]}}
    spec, _summary = knee_law_spec(mode="active-resistive", settings=KneeAssistSettings(), device_info=plant.info(), patient_limits=limits)
    values = list(plant.read())
    values[STATE_SCHEMAS["knee_exo"].index("knee_angle_rad")] = math.radians(40.0)
    with pytest.raises(LawFault, match="outside the patient's range"):
        spec.build(0.01).control(tuple(values), 0.0)


@pytest.mark.parametrize("mode", ["active-resistive", "active-assisted", "passive"])
def test_cable_law_keeps_tensions_in_limits_and_rows_match_channels(mode):
    plant = make_plant("cable", period_s=0.01)
    spec = cable_law_spec(mode=mode, settings=CableSettings(), device_info=plant.info(), patient_limits=default_limits())
    command, row = _run(spec.build(0.01), plant, 0.01, 300)
    assert len(row) == len(spec.channels) and all(math.isfinite(v) for v in row)
    assert all(0.1 - 1e-9 <= f <= 100.0 + 1e-9 for f in command)


def test_cable_law_faults_outside_the_range_and_refuses_bad_limits_before_motion():
    plant = make_plant("cable", period_s=0.01)
    spec = cable_law_spec(mode="active-resistive", settings=CableSettings(), device_info=plant.info(),
                          patient_limits=default_limits())
    values = list(plant.read())
    values[2] = math.radians(150.0)  # knee beyond 135 deg
    with pytest.raises(LawFault, match="knee angle"):
        spec.build(0.01).control(tuple(values), 0.0)
    with pytest.raises(ValueError, match="F_min"):
        cable_law_spec(mode="active-resistive", settings=CableSettings(f_min_N=20.0, f_max_N=10.0),
                       device_info=plant.info(), patient_limits=default_limits())


def test_cable_settings_carry_the_impedance_and_a_range_inside_the_patients():
    plant = make_plant("cable", period_s=0.01)
    settings = CableSettings(M_d_Nms2_per_rad=2.0, C_d_Nms_per_rad=20.0, K_d_Nm_per_rad=40.0,
                             hip_rom_deg=(0.0, 70.0), knee_rom_deg=(5.0, 100.0))
    spec = cable_law_spec(mode="active-resistive", settings=settings, device_info=plant.info(), patient_limits=default_limits())
    assert spec.gains.M_d_Nms2_per_rad == (2.0, 2.0) and spec.gains.C_d_Nms_per_rad == (20.0, 20.0)
    assert spec.gains.K_d_Nm_per_rad == (40.0, 40.0)
    # The robot's hip flexion is negative (eq. 43); the knee's is as the patient's limits give it.
    hip, knee = spec.rom_rad
    assert hip == pytest.approx((math.radians(-70.0), 0.0)) and knee == pytest.approx((math.radians(5.0), math.radians(100.0)))
    # The patient's range is the most a session gets, and the refusal names the field.
    wide = CableSettings(knee_rom_deg=(0.0, 150.0))
    with pytest.raises(ValueError, match=r"knee_rom_deg \[0, 150\] deg leaves the patient's range \[0, 135\] deg"):
        cable_law_spec(mode="active-resistive", settings=wide, device_info=plant.info(), patient_limits=default_limits())
    with pytest.raises(ValueError, match="low < high"):
        CableSettings(hip_rom_deg=(60.0, 10.0))


def test_a_cable_session_started_on_a_moving_leg_does_not_throw_the_knee_past_full_extension():
    """A clinic's rotation: one session stops, the next starts 0.3 s later with the leg still moving.

    The effort patient used to start at eqs. 46-49's full reference torque in one period,
    which holds a leg at rest at full extension; on this leg it threw the knee to -5.4 deg
    within 0.12 s (the session faults past -5.7 deg). It now eases in
    (``hardware.node.plant.CABLE_EFFORT_EASE_IN_S``).
    """
    plant = make_plant("cable", period_s=0.01, seed=0)
    spec = cable_law_spec(mode="active-resistive", settings=CableSettings(), device_info=plant.info(),
                          patient_limits=default_limits())
    _run(spec.build(0.01), plant, 0.01, 2050)  # the first session: 20.5 s, stopped mid-motion
    for _ in range(30):  # 0.3 s in the safe state
        plant.write(None)
        plant.advance(0.01)
    law = spec.build(0.01)
    knee_min_rad = math.inf
    for i in range(100):  # the next session's first second (a LawFault here fails the test)
        values = plant.read()
        knee_min_rad = min(knee_min_rad, values[2])
        command, _row = law.control(values, i * 0.01)
        plant.write(command)
        plant.advance(0.01)
    print(f"knee minimum in the second session's first second: {math.degrees(knee_min_rad):.2f} deg")
    assert knee_min_rad > math.radians(-1.0)
