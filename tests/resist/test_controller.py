"""The per-sample controller: validation before motion, bounds on every sample, no allocation growth."""

import math
import tracemalloc

import numpy as np
import pytest

from backend.resist.calibration import calibrate
from backend.resist.controller import CableController, ConfigError, ControllerConfig
from backend.resist.force_distribution import ForceLimits, LimitsError
from backend.resist.impedance import GainError, ImpedanceGains
from hardware.plants.cable_leg import CableGeometry, GeometryError, InnateTorqueModel, ReferenceMotion
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator


class RecordingPlant:
    """A plant that remembers whether anything was commanded."""

    def __init__(self):
        self.sim = CableRobotSimulator(CableRobotConfig())
        self.applied = 0

    def measure(self):
        return self.sim.measure()

    def apply(self, forces):
        self.applied += 1
        self.sim.apply(forces)

    def advance(self, dt):
        self.sim.advance(dt)


@pytest.mark.parametrize(
    "config, error, message",
    [
        (lambda: ControllerConfig(limits=ForceLimits(f_min_N=150.0, f_max_N=100.0)), LimitsError, "above F_max"),
        (lambda: ControllerConfig(cables=CableGeometry(d=(0.333, 0.667, 0.0, 0.0), w_m=(0.1, -0.1, 0.0, 0.0))), GeometryError,
         "singular cable geometry"),
        (lambda: ControllerConfig(gains=ImpedanceGains(C_d_Nms_per_rad=-12.0)), GainError, "C_d"),
        (lambda: ControllerConfig(initial_forces_N=(0.1, 0.1, 0.0, 0.1)), LimitsError, "cable 3 starts at 0 N"),
        (lambda: ControllerConfig(gains=ImpedanceGains.passive(), range_of_motion_rad=((-0.5, 0.2), (0.0, 2.0))), ConfigError,
         "leaves the range of motion"),
        (lambda: ControllerConfig(period_s=0.0), ConfigError, "period"),
    ],
)
def test_bad_configuration_is_rejected_before_any_motion(config, error, message):
    with pytest.raises(error, match=message):
        config().validate()
    # The calibration (the first motion of a session) refuses to start: nothing was commanded.
    plant = RecordingPlant()
    with pytest.raises(error, match=message):
        calibrate(plant, config(), duration_s=1.0)
    assert plant.applied == 0


def test_every_sample_respects_the_force_limits_and_step():
    sim = CableRobotSimulator(CableRobotConfig(seed=8))
    sim.start_patient_effort()
    ctrl = CableController(ControllerConfig())
    prev = np.array(ctrl.config.initial_forces_N)
    for _ in range(500):
        out = ctrl.step(sim.measure())
        f = np.array(out.forces_N)
        assert np.all(f >= 0.1) and np.all(f <= 100.0)
        assert np.all(np.abs(f - prev) <= 2.0)
        prev = f
        sim.apply(out.forces_N)
        sim.advance(0.01)


def test_step_does_not_accumulate_memory():
    sim = CableRobotSimulator(CableRobotConfig(seed=9))
    sim.start_patient_effort()
    ctrl = CableController(ControllerConfig())
    m = sim.measure()
    for _ in range(50):
        ctrl.step(m)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(2000):
        ctrl.step(m)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename"))
    assert grown < 20_000  # bytes: a few reused buffers at most, nothing per sample


def test_passive_tracking_is_accurate_when_the_forces_are_unconstrained():
    # Eq. 44 with an exact model: with forces free to move (limits wide) the leg follows eq. 43 closely.
    # (No innate torque: its change over the one-sample delay of tau_hat would add about 0.02 rad.)
    limits = ForceLimits(f_min_N=0.1, f_max_N=5000.0, df_max_N=5000.0)
    none = InnateTorqueModel(hip_stiffness_Nm_per_rad2=0, knee_stiffness_Nm_per_rad2=0, tissue_stiffness_Nm_per_rad2=0,
                             hip_damping_Nms_per_rad3=0, knee_damping_Nms_per_rad3=0, tissue_damping_Nms_per_rad3=0)
    sim = CableRobotSimulator(CableRobotConfig(innate=none, innate_tolerance=0.0, max_cable_force_N=1e5, seed=1))
    ctrl = CableController(ControllerConfig(gains=ImpedanceGains.passive(), limits=limits,
                                            reference=ReferenceMotion(hip_scales=(0.3,), knee_scales=(0.3,))))
    err = []
    for k in range(400):
        out = ctrl.step(sim.measure())
        sim.apply(out.forces_N)
        sim.advance(0.01)
        err.append(np.array(out.theta_d_rad) - np.array(sim.measure()[1:3]))
    assert np.sqrt(np.mean(np.array(err[50:]) ** 2)) < 0.005


def test_outputs_are_finite_and_the_sign_product_matches_the_torques():
    sim = CableRobotSimulator(CableRobotConfig(seed=10))
    sim.start_patient_effort()
    ctrl = CableController(ControllerConfig())
    for _ in range(200):
        out = ctrl.step(sim.measure())
        assert all(math.isfinite(v) for v in out.forces_N + out.tau_d_Nm + out.tau_cable_Nm + out.tau_p_hat_Nm)
        for j in range(2):
            assert out.sign_product[j] == np.sign(out.tau_p_hat_Nm[j]) * np.sign(out.tau_cable_Nm[j])
        sim.apply(out.forces_N)
        sim.advance(0.01)


@pytest.mark.parametrize("bad", [(0.0,) * 10, (0.0, math.nan) + (0.0,) * 9, (0.0, 0.0, math.inf) + (0.0,) * 8])
def test_malformed_measurements_are_rejected(bad):
    ctrl = CableController(ControllerConfig())
    with pytest.raises(ValueError, match="11 finite numbers"):
        ctrl.step(bad)
    assert ctrl.k == 0


def test_output_says_whether_the_leg_is_inside_the_range_of_motion():
    ctrl = CableController(ControllerConfig(range_of_motion_rad=((-1.0, 0.2), (0.0, 1.5))))
    assert ctrl.step((0.0, -0.5, 0.5, 0, 0, 0, 0, 0.1, 0.1, 0.1, 0.1)).in_range
    assert not ctrl.step((0.01, -0.5, 1.6, 0, 0, 0, 0, 0.1, 0.1, 0.1, 0.1)).in_range
