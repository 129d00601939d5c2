"""The simulated cable robot (hardware/sim/cable_robot.py): sensors, delay, patient, safe state.

(Kept with the resist tests, which own it; it mirrors hardware/sim/cable_robot.py.)
"""

import math

import numpy as np
import pytest

from hardware.plants.cable_leg import TABLE2_PATIENT, InnateTorqueModel, ReferenceMotion, cable_jacobian, leg_terms
from hardware.sim.cable_robot import (
    CableRobotConfig,
    CableRobotSimulator,
    PatientEffort,
    PatientEffortModel,
    reference_torque_Nm,
)

NO_INNATE = InnateTorqueModel(hip_stiffness_Nm_per_rad2=0, knee_stiffness_Nm_per_rad2=0, tissue_stiffness_Nm_per_rad2=0,
                              hip_damping_Nms_per_rad3=0, knee_damping_Nms_per_rad3=0, tissue_damping_Nms_per_rad3=0)


def test_torque_sensor_reports_eq12_one_period_late():
    sim = CableRobotSimulator(CableRobotConfig(seed=3))
    sim.start_patient_effort()
    for _ in range(30):
        sim.apply((3.0, 8.0, 5.0, 2.0))
        sim.advance(0.01)
    before = sim.measure()
    # Sample the truth at the start of the next period, then check it arrives one period later.
    t1, t2, w1, w2 = before[1:5]
    sim.apply((4.0, 7.0, 6.0, 1.0))
    sim.advance(0.01)
    after = sim.measure()
    leg = TABLE2_PATIENT
    *_, g1, g2 = leg_terms(leg, t1, t2, w1, w2)
    bf = cable_jacobian((t1, t2)) @ np.array([4.0, 7.0, 6.0, 1.0])
    tp, tm = sim.truth["tau_p"], sim.truth["tau_m"]
    expected = (-leg.C1_Nms_per_rad * w1 - leg.K1_Nm_per_rad * t1 - g1 + bf[0] + tp[0] + tm[0],
                -leg.C2_Nms_per_rad * w2 - leg.K2_Nm_per_rad * t2 - g2 + bf[1] + tp[1] + tm[1])
    assert after.tau_net_hip_Nm == pytest.approx(expected[0], abs=1e-12)
    assert after.tau_net_knee_Nm == pytest.approx(expected[1], abs=1e-12)
    assert after[7:11] == (4.0, 7.0, 6.0, 1.0)
    assert after.t_s == pytest.approx(before.t_s + 0.01)


def test_euler_with_one_substep_is_eq10():
    cfg = CableRobotConfig(integrator="euler", substeps=1, innate=NO_INNATE, innate_tolerance=0.0, initial_theta_rad=(-0.4, 0.3),
                           initial_omega_rad_per_s=(0.5, -0.2))
    sim = CableRobotSimulator(cfg)
    f = np.array([5.0, 1.0, 9.0, 3.0])
    sim.apply(tuple(f))
    sim.advance(cfg.period_s)
    th, w = np.array([-0.4, 0.3]), np.array([0.5, -0.2])
    m11, m12, m22, cw1, cw2, g1, g2 = leg_terms(TABLE2_PATIENT, *th, *w)
    M = np.array([[m11, m12], [m12, m22]])
    rhs = cable_jacobian(th) @ f - np.array([cw1, cw2]) - np.array([0.2, 0.2]) * w - th - np.array([g1, g2])
    T = cfg.period_s
    np.testing.assert_allclose(sim.theta, th + T * w, rtol=1e-12)
    np.testing.assert_allclose(sim.omega, w + T * np.linalg.solve(M, rhs), rtol=1e-12)


def test_rk4_conserves_energy_of_the_undamped_free_leg():
    from dataclasses import replace

    leg = replace(TABLE2_PATIENT, C1_Nms_per_rad=0.0, C2_Nms_per_rad=0.0)
    cfg = CableRobotConfig(leg=leg, innate=NO_INNATE, innate_tolerance=0.0, initial_theta_rad=(-0.8, 0.6), initial_forces_N=(0, 0, 0, 0))

    def energy(sim):
        m11, m12, m22, *_ = leg_terms(leg, *sim.theta, 0.0, 0.0)
        w = np.array(sim.omega)
        kin = 0.5 * w @ np.array([[m11, m12], [m12, m22]]) @ w
        t1, t2 = sim.theta
        g = leg.gravity_m_per_s2
        pot = -(leg.m1_kg * leg.c1 + leg.m2_kg) * g * leg.l1_m * math.cos(t1) - leg.m2_kg * g * leg.c2 * leg.l2_m * math.cos(t1 + t2)
        return kin + pot + 0.5 * (t1**2 + t2**2)  # + the joint springs K = 1

    sim = CableRobotSimulator(cfg)
    e0 = energy(sim)
    sim.apply((0.0, 0.0, 0.0, 0.0))
    sim.advance(2.0)
    assert abs(energy(sim) - e0) < 1e-5 * abs(e0)


def test_patient_torque_follows_eqs_46_to_49():
    rng = np.random.default_rng(4)
    t = np.arange(300) * 0.01
    ref = np.column_stack([-20 * np.sin(3 * t), 3 * np.cos(4 * t)])  # crosses zero on both joints
    p = PatientEffort(ref, 0.01, rng)
    taus = np.array([p.next() for _ in range(len(t))])
    for j in range(2):
        lo = np.minimum(0.9 * ref[:, j], 1.1 * ref[:, j])
        hi = np.maximum(0.9 * ref[:, j], 1.1 * ref[:, j])
        assert np.all(taus[:, j] >= lo - 1e-12) and np.all(taus[:, j] <= hi + 1e-12)  # eq. 49's band
    # Inside the band the rate limit of eq. 46 holds: 14 and 7.5 N m per 10 ms.
    steep = np.column_stack([np.linspace(10, 400, 50), np.linspace(10, 400, 50)])
    q = PatientEffort(steep, 0.01, np.random.default_rng(1))
    out = np.array([q.next() for _ in range(50)])
    inside = (out >= 0.9 * steep + 1e-9) & (out <= 1.1 * steep - 1e-9)
    steps = np.abs(np.diff(out, axis=0))
    assert np.all(steps[:, 0][inside[1:, 0]] <= 14.0 + 1e-9) and np.all(steps[:, 1][inside[1:, 1]] <= 7.5 + 1e-9)
    assert np.any(inside[1:, 1] & (steps[:, 1] > 7.5 - 1e-9))  # the knee limit binds here


def test_reference_torque_moves_the_leg_along_eq43_alone():
    # A patient producing exactly tau_r (fraction 1) with slack-free minimal cables follows eq. 43:
    # tau_r is the torque of the motion, here by inverse dynamics.
    cfg = CableRobotConfig(innate_tolerance=0.0, initial_forces_N=(0.0, 0.0, 0.0, 0.0), substeps=10)
    sim = CableRobotSimulator(cfg)
    motion = ReferenceMotion()
    # tau is held over each period: use the mid-period value so the ZOH error is second order.
    ref = reference_torque_Nm(200, cfg.period_s, innate=cfg.innate, motion=ReferenceMotion(period_s=2.0))
    mid = 0.5 * (ref + np.roll(ref, -1, axis=0))
    mid[-1] = ref[-1]
    sim.start_patient_effort(mid, PatientEffortModel(1.0, 1.0, (1e6, 1e6)))
    err = []
    for k in range(200):
        sim.apply((0.0, 0.0, 0.0, 0.0))
        sim.advance(cfg.period_s)
        err.append(np.array(sim.theta) - np.array(motion.at((k + 1) * cfg.period_s)[0]))
    assert np.max(np.abs(err)) < 0.02


def test_safe_state_ramps_to_minimum_tension_without_jumps():
    sim = CableRobotSimulator(CableRobotConfig())
    sim.apply((30.0, 3.0, 0.5, 10.0))
    sim.advance(0.01)
    previous = list(sim.forces_N)
    for _ in range(20):
        sim.apply(None)
        sim.advance(0.01)
        assert all(abs(a - b) <= 2.0 + 1e-12 for a, b in zip(sim.forces_N, previous))
        previous = list(sim.forces_N)
    assert sim.safe_state and sim.forces_N == [0.1, 0.1, 0.1, 0.1]


@pytest.mark.parametrize("bad", [(1.0, 2.0, 3.0), (1.0, math.nan, 1.0, 1.0), ("a", 1, 1, 1)])
def test_malformed_commands_are_rejected(bad):
    with pytest.raises(ValueError):
        CableRobotSimulator().apply(bad)


def test_drives_clamp_pushing_commands_and_count_them():
    sim = CableRobotSimulator()
    sim.apply((-5.0, 1.0, 1.0, 1e6))
    assert sim.forces_N == [0.0, 1.0, 1.0, 200.0] and sim.clamped_commands == 1


def test_parameter_tolerance_perturbs_the_simulated_leg_only():
    sim = CableRobotSimulator(CableRobotConfig(parameter_tolerance=0.05, seed=2))
    ratios = [sim.leg.m1_kg / 6.8, sim.leg.c2 / 0.45, sim.leg.l1_m / 0.472]
    assert 0.95 <= ratios[0] <= 1.05 and ratios[0] != 1.0 and 0.95 <= ratios[1] <= 1.05 and ratios[2] == 1.0


@pytest.mark.parametrize("bad", [dict(period_s=0), dict(substeps=0), dict(integrator="leapfrog"), dict(innate_tolerance=1.5),
                                 dict(initial_forces_N=(1, 1, 1))])
def test_bad_config_is_rejected(bad):
    with pytest.raises(ValueError):
        CableRobotConfig(**bad)


def test_info_is_json_ready_for_the_device_node():
    import json

    info = json.loads(json.dumps(CableRobotSimulator().info()))
    assert info["kind"] == "cable" and info["measurement_fields"][0] == "t_s" and len(info["measurement_fields"]) == 11


@pytest.mark.parametrize("innate", [NO_INNATE, InnateTorqueModel()])
def test_knee_reference_torque_changes_sign_twice_per_cycle_the_hips_never(innate):
    """The torque that moves the leg along eq. 43 (Table 2): the knee's crosses zero at t = 0.49 s
    and 1.40 s of every cycle and is under 0.25 N m for 11.5 % of the time; the hip's stays
    in -20.4 .. -8.6 N m. This is why a sign criterion is fragile at the knee only."""
    tau_r = reference_torque_Nm(2000, 0.01, innate=innate)
    s = np.sign(tau_r)
    knee = np.flatnonzero(s[1:, 1] != s[:-1, 1])
    hip = np.flatnonzero(s[1:, 0] != s[:-1, 0])
    assert hip.size == 0 and tau_r[:, 0].max() < -8.0
    assert knee.size == 20
    np.testing.assert_allclose(0.01 * knee[:2], [0.49, 1.40], atol=0.011)
    assert 0.10 < np.mean(np.abs(tau_r[:, 1]) < 0.25) < 0.13


def test_patient_effort_eases_in_without_changing_eqs_46_to_49():
    ref = np.tile([[4.0, -2.0]], (50, 1))
    plain = PatientEffort(ref, 0.01, np.random.default_rng(5))
    eased = PatientEffort(ref, 0.01, np.random.default_rng(5), ease_in_steps=4)
    for k in range(1, 8):
        a, b = plain.next(), eased.next()
        share = min(1.0, k / 4)
        assert b == pytest.approx((share * a[0], share * a[1]))
    with pytest.raises(ValueError, match="ease_in_steps"):
        PatientEffort(ref, 0.01, np.random.default_rng(5), ease_in_steps=-1)
