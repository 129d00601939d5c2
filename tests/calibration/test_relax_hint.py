"""The simulated cable robot's relax hint (hardware/node/plant.py) and the calibration
session's pieces in backend/session (cable_law_spec for the manoeuvre, the echo of
the calibration a session uses)."""

from __future__ import annotations

import math

import pytest

from backend.resist.calibration import CALIBRATION_MOTION
from backend.session.cable_law import MotionThenRest, cable_law_spec
from backend.session.models import SessionRecord
from backend.session.schemas import CableSettings
from backend.session.service import read_record
from backend.timeutil import utcnow
from hardware.node.plant import RELAX_HINT_TTL_S, make_plant

COMMAND = (5.0, 5.0, 5.0, 5.0)


def _robot():
    return make_plant("cable", period_s=0.01)


def _session(robot, periods=3):
    for _ in range(periods):
        robot.write(COMMAND)
        robot.advance(0.01)
    working = robot.sim.patient is not None
    robot.write(None)  # the session ends: safe state
    robot.advance(0.01)
    return working


def test_the_patient_works_in_every_session_unless_asked_to_relax_for_the_next_one():
    robot = _robot()
    assert _session(robot) is True
    answer = robot.configure({"patient": "relax"})
    assert answer["applies_to"] == "next session"
    assert _session(robot) is False  # the calibration
    assert _session(robot) is True  # the hint is spent: effort again


def test_a_hint_no_session_used_expires():
    robot = _robot()
    robot.configure({"patient": "relax"})
    robot.advance(RELAX_HINT_TTL_S + 0.5)
    assert _session(robot) is True


def test_a_hint_during_a_session_is_for_the_next_one():
    robot = _robot()
    robot.write(COMMAND)
    robot.configure({"patient": "relax"})
    robot.advance(0.01)
    assert robot.sim.patient is not None  # the running session keeps its working patient
    robot.write(None)
    assert _session(robot) is False


@pytest.mark.parametrize("request_", [{"patient": "work"}, {"patient": "relax", "x": 1}, None, ["relax"]])
def test_other_hints_are_refused(request_):
    with pytest.raises(ValueError, match="patient"):
        _robot().configure(request_)


def test_the_device_says_it_takes_the_hint():
    assert _robot().info()["config"] == {"patient": ["relax"]}


LIMITS = {"rom_deg": {"hip": [-20.0, 120.0], "knee": [0.0, 135.0]}, "max_interaction_force_N": 300.0,
          "max_joint_torque_Nm": 60.0}
INFO = {"hard_limits": {"force_N": [0.0, 200.0]}, "period_s": 0.01}


def test_the_manoeuvre_is_passive_along_the_calibration_motion_then_at_rest():
    spec = cable_law_spec(mode="calibration", settings=CableSettings(alpha=0.0, K_tau=0.0), device_info=INFO,
                          patient_limits=LIMITS, reference=MotionThenRest(CALIBRATION_MOTION, 20.0))
    g = spec.gains
    assert (g.mode, g.alpha, g.K_tau) == ("passive", (0.0, 0.0), (0.0, 0.0))
    cfg = spec.controller_config(0.01)
    assert cfg.reference.at(7.3) == CALIBRATION_MOTION.at(7.3)
    assert cfg.reference.at(25.0) == CALIBRATION_MOTION.at(20.0) and cfg.reference.at(25.0)[1] == pytest.approx((0.0, 0.0))


def test_a_patient_whose_range_excludes_the_manoeuvre_is_refused_before_motion():
    narrow = {**LIMITS, "rom_deg": {"hip": [-20.0, 30.0], "knee": [0.0, 135.0]}}  # hip flexion to 30 deg only
    with pytest.raises(ValueError, match="range of motion"):
        cable_law_spec(mode="calibration", settings=CableSettings(alpha=0.0, K_tau=0.0), device_info=INFO,
                       patient_limits=narrow, reference=MotionThenRest(CALIBRATION_MOTION, 20.0))
    assert math.degrees(-CALIBRATION_MOTION.angle_range_rad()[0][0]) == pytest.approx(36.0)


def _record(**gains):
    return SessionRecord(id="s", patient_id=1, therapist_id=2, device_id="cable-1", device_kind="cable",
                         mode="active-resistive", gains={"resist": CableSettings().model_dump(), **gains},
                         trajectory={"kind": "hold", "amplitude_m": 0.0, "frequency_hz": 0.0}, state="stopped",
                         started_at=utcnow(), stats={})


def test_a_finished_cable_session_echoes_its_calibration():
    assert read_record(_record(calibration_id=7)).calibration_id == 7
    assert read_record(_record()).calibration_id is None  # rows from before calibrations existed
    calibration = _record()
    calibration.mode = "calibration"
    assert read_record(calibration).mode == "calibration"
