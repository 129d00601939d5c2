"""The knee exoskeleton plant and simulator (seed 000, eqs. 1-32, Table 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.plants.knee_exo import (
    TABLE1,
    TABLE1_PARTS,
    combine_segment,
    knee_acceleration,
    knee_state_from_angle,
    knee_torque_N_m,
    linearise,
    phi2_from_knee_angle,
    sea_length_change_m,
    sea_lever_arm_m,
    thigh_angle,
)
from hardware.sim.knee_exo import KneeExoSimConfig, KneeExoSimulator, PatientModel


def test_unswapped_thigh_masses_reproduce_the_combined_values():
    # Table 1 prints M1^h = 2.4, M1^e = 10.1; only the swapped order gives its combined CoM and inertia.
    m, c, i = combine_segment(**TABLE1_PARTS["thigh"])
    assert (m, round(c, 3), round(i, 3)) == (12.5, 0.211, 0.547)
    assert c == pytest.approx(TABLE1.Lcg1_m, abs=0.002) and i == pytest.approx(TABLE1.I1_kg_m2, abs=0.002)
    printed = dict(TABLE1_PARTS["thigh"], m_h=2.4, m_e=10.1)
    assert abs(combine_segment(**printed)[1] - TABLE1.Lcg1_m) > 0.05
    m, c, i = combine_segment(**TABLE1_PARTS["shank"])
    assert c == pytest.approx(TABLE1.Lcg2_m, abs=0.001) and i == pytest.approx(TABLE1.I2_kg_m2, abs=0.001)


def test_linearisation_numbers_of_the_digest():
    lin = linearise()
    assert lin.L_e0_m == pytest.approx(0.55)
    assert lin.rho_m_per_rad == pytest.approx(-0.05)
    assert lin.K_s_N_m_per_rad == pytest.approx(21.5)
    assert lin.gamma_kg_m2 == pytest.approx(0.0426, abs=5e-5)
    assert lin.lambda_N_m_per_rad == pytest.approx(8.94, abs=0.005)
    assert lin.psi_N_m_s_per_rad == 1.55


def test_nonlinear_model_linearises_to_eq_31():
    # Central differences of the nonlinear inverse dynamics about upright give eq. 31's coefficients.
    lin, e = linearise(), 1e-6
    f = knee_torque_N_m

    def d(i):
        args = [0.0, 0.0, 0.0, 0.0, 0.0]
        args[i] = e
        hi = f(*args)
        args[i] = -e
        return (hi - f(*args)) / (2 * e)

    rho2 = lin.rho_m_per_rad**2
    assert d(0) == pytest.approx(lin.lambda_N_m_per_rad + rho2 * TABLE1.K_s_N_per_m, rel=1e-6)
    assert d(1) == pytest.approx(lin.psi_N_m_s_per_rad + rho2 * TABLE1.B_s_N_s_per_m, rel=1e-6)
    assert d(2) == pytest.approx(lin.gamma_kg_m2, rel=1e-6)
    assert d(3) == pytest.approx(-lin.rho_m_per_rad * TABLE1.K_s_N_per_m, rel=1e-6)
    assert d(4) == pytest.approx(-lin.rho_m_per_rad * TABLE1.B_s_N_s_per_m, rel=1e-6)


def test_kinematics_keep_the_ankle_on_the_hip_vertical():
    for phi_h in (0.0, 0.3, 0.9, 1.4):
        phi2 = phi2_from_knee_angle(phi_h)
        phi1, _ = thigh_angle(phi2)
        assert phi2 - phi1 == pytest.approx(phi_h, abs=1e-12)
        assert TABLE1.L1_m * math.cos(phi1) + TABLE1.L2_m * math.cos(phi2) == pytest.approx(0.0, abs=1e-12)
        # Lever arm is the derivative of Delta L_e.
        h = 1e-6
        assert sea_lever_arm_m(phi_h) == pytest.approx((sea_length_change_m(phi_h + h) - sea_length_change_m(phi_h - h)) / (2 * h), rel=1e-6)


def test_forward_and_inverse_dynamics_agree():
    for phi_h, v, a, xm, xmd in ((0.4, 1.0, -3.0, -0.03, 0.05), (1.1, -2.0, 5.0, -0.12, -0.1)):
        tau = knee_torque_N_m(phi_h, v, a, xm, xmd)
        phi2, phi2_d, phi2_dd = knee_state_from_angle(phi_h, v, a)
        acc, _ = knee_acceleration(phi2, phi2_d, tau, xm, xmd)
        assert acc == pytest.approx(phi2_dd, rel=1e-9)


def test_unassisted_means_an_undeflected_spring():
    tau_none = knee_torque_N_m(0.6, 1.5, -2.0, None, None)
    dl = sea_length_change_m(0.6)
    assert knee_torque_N_m(0.6, 1.5, -2.0, dl, sea_lever_arm_m(0.6) * 1.5) == pytest.approx(tau_none)


def _run(sim, seconds, command=None):
    out = []
    for _ in range(int(round(seconds / sim.config.period_s))):
        sim.apply(command(sim) if command else None)
        sim.advance(sim.config.period_s)
        out.append(sim.measure())
    return np.array(out)


def test_patient_swings_at_the_chosen_frequency():
    w = 3.8
    sim = KneeExoSimulator(KneeExoSimConfig(emg=None), PatientModel(frequency_rad_s=w, amplitude_rad=0.3, mean_rad=0.4))
    m = _run(sim, 6.0)
    angle = m[2000:, 0]
    n_fft = 1 << 18  # zero padding: a fine frequency grid
    spec = np.abs(np.fft.rfft(angle - angle.mean(), n=n_fft))
    f = np.fft.rfftfreq(n_fft, 0.001) * 2 * np.pi
    assert f[np.argmax(spec)] == pytest.approx(w, rel=0.05)
    assert (angle.max() - angle.min()) / 2 == pytest.approx(0.3, rel=0.05)
    assert angle.mean() == pytest.approx(0.4, abs=0.03)


def test_safe_state_keeps_the_spring_undeflected():
    sim = KneeExoSimulator(KneeExoSimConfig(emg=None), PatientModel(frequency_rad_s=3.8))
    m = _run(sim, 3.0)
    assert np.all(m[:, 10] == 1.0)
    # The carriage follows the spring: deflection under a millimetre, SEA torque small against the muscle's.
    assert np.abs(m[:, 2]).max() < 1e-3
    assert np.sqrt(np.mean(m[1000:, 6] ** 2)) < 0.2 * np.sqrt(np.mean(m[1000:, 7] ** 2))


def test_stepper_quantises_limits_and_stalls():
    cfg = KneeExoSimConfig(emg=None)
    sim = KneeExoSimulator(cfg, PatientModel(active=False))
    sim.apply(0.02)
    for _ in range(20):
        sim.advance(0.001)
    m = sim.measure()
    # Speed limit: at most v_max * t after 20 ms (from rest).
    assert abs(m.motor_position_m) <= cfg.max_speed_m_per_s * 0.02 + cfg.step_m
    assert m.motor_position_m / cfg.step_m == pytest.approx(round(m.motor_position_m / cfg.step_m), abs=1e-9)
    # Pull a large deflection into the spring while the patient holds the knee: the motor stalls.
    sim = KneeExoSimulator(cfg, PatientModel(frequency_rad_s=0.0, amplitude_rad=0.0, mean_rad=0.2, weakness=0.0, healthy_max_torque_N_m=200.0, stiffness_N_m_per_rad=500.0))
    stalled = _run(sim, 1.5, command=lambda s: -0.2 if s.t_s > 1.0 else None)[:, 9]
    assert stalled.max() == 1.0
    assert abs(sim.force_N) <= cfg.max_force_N * 1.05


def test_bad_command_is_refused():
    sim = KneeExoSimulator(KneeExoSimConfig(emg=None))
    with pytest.raises(ValueError, match="x_m command must be finite"):
        sim.apply(float("nan"))
    with pytest.raises(ValueError, match="weakness must be in"):
        PatientModel(weakness=1.0)


def test_emg_blocks_run_with_the_simulation():
    sim = KneeExoSimulator(KneeExoSimConfig(), PatientModel(frequency_rad_s=2.0))
    _run(sim, 0.3)
    first, block = sim.read_emg()
    assert first == 0 and block.shape == (3, 301)
    _run(sim, 0.2)
    first, block = sim.read_emg()
    assert first == 301 and block.shape == (3, 200)


def test_the_simulated_wearer_contracts_maximally_when_the_plant_is_told_so():
    from hardware.node.plant import SimulatedKneeExo
    from hardware.sim.knee_exo import MUSCLE_SHARES, Contraction

    plant = SimulatedKneeExo(KneeExoSimConfig(period_s=0.01), PatientModel(frequency_rad_s=3.8, weakness=0.5))
    assert plant.info()["config"] == {"patient": ["contract"]}
    for bad in ({"patient": "relax"}, {"patient": "contract", "onset_s": -1.0}, {"patient": "contract", "hold_s": "4"},
                {"patient": "contract", "hold_s": 0.5, "ramp_s": 0.5}, {"patient": "contract", "extra": 1}, None):
        with pytest.raises(ValueError):
            plant.configure(bad)
    applied = plant.configure({"patient": "contract", "onset_s": 1.0, "hold_s": 2.0})
    assert applied["applies_to"] == "next session" and applied["hold_s"] == 2.0
    # Nothing happens before the session's first command: the wearer still swings.
    plant.write(None)
    plant.advance(0.5)
    assert not plant.sim.contracting
    muscle, emg = [], []
    x_hold = plant.read()[3]
    for _ in range(400):  # 4 s of a session holding the carriage still
        plant.write((x_hold, 1.0, 0.0))
        plant.advance(0.01)
        muscle.append(plant.read()[7])
    emg = plant.read_emg()[1][:, 500:]  # volts, from 0.5 s into the session on
    muscle = np.array(muscle)
    capacity = plant.sim.patient.capacity_N_m
    assert np.abs(muscle[:90]).max() < 1e-9  # resting before the onset (1 s)
    assert muscle[150:250].min() == pytest.approx(-capacity)  # full effort, into extension
    assert np.abs(muscle[320:]).max() < 1e-9  # resting again after the hold
    # The EMG of the push: the largest share's muscle at activation 1 (plus tone), the others at their share.
    push = emg[:, 1500:2500]  # 2.0-3.0 s of the session
    rms_mV = np.sqrt(np.mean(push**2, axis=1)) * 1e3
    expected = [0.02 + s / max(MUSCLE_SHARES) for s in MUSCLE_SHARES]
    amplitude_mV = np.asarray(plant.config.emg.amplitude_mV)
    assert rms_mV == pytest.approx(amplitude_mV * np.asarray(expected), rel=0.15)
    # A pause longer than a watchdog blip, then a new session: the contraction is over, the swing is back.
    plant.write(None)
    plant.advance(1.5)
    plant.write((x_hold, 1.0, 0.0))
    assert not plant.sim.contracting
    assert Contraction(onset_s=0.0, hold_s=1.0, ramp_s=0.0).level(0.5) == 1.0
