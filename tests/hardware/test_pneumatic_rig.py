"""The simulated servo-pneumatic rig behaves as seed 002 models it."""

import math

import numpy as np

from hardware.plants.pneumatic_cylinder import stiffness_from_pressures
from hardware.sim.patient import VoluntaryForce
from hardware.sim.pneumatic_rig import PneumaticRigConfig, PneumaticRigSimulator


def test_gas_law_gives_the_stiffness_of_eq7():
    sim = PneumaticRigSimulator(PneumaticRigConfig.from_profile())
    for x in (-0.1, -0.03, 0.0, 0.05, 0.1):
        sim.x_m = x
        p1, p2 = sim.pressures_Pa()
        f0 = sim.piston_force_N()
        sim.x_m = x + 1e-7
        slope = -(sim.piston_force_N() - f0) / 1e-7
        assert math.isclose(slope, float(stiffness_from_pressures(p1, p2, x)), rel_tol=1e-4)


def test_stiffness_level_is_the_nominal_one_at_mid_stroke_and_rises_to_the_ends():
    sim = PneumaticRigSimulator(PneumaticRigConfig.from_profile(nominal_stiffness_N_per_m=10000.0))
    assert math.isclose(sim.stiffness_N_per_m(), 10000.0, rel_tol=1e-9)
    sim.m1_kg, sim.m2_kg = sim._target_masses(0.1)
    sim.x_m = 0.1
    # Near an end the small chamber stiffens the actuator (seed 002, Fig. 12: 33 kN/m).
    assert sim.stiffness_N_per_m() > 20000.0


def _held_piston_config(**kw):
    # A huge leg mass holds the piston still, so the valves' lag shows alone.
    return PneumaticRigConfig.from_profile(leg_mass_kg=1e7, position_noise_m=0, force_noise_N=0, pressure_noise_Pa=0, **kw)


def test_valves_realise_the_first_order_lag_tau_a():
    cfg = _held_piston_config(tau_a_s=0.04)
    sim = PneumaticRigSimulator(cfg)
    forces = []
    for _ in range(20):
        sim.apply(50.0)  # u_c = k x_e; the piston is at 0, so F_p should head to 50 N
        sim.advance(cfg.period_s)
        forces.append(sim.piston_force_N())
    t = cfg.period_s * np.arange(1, 21)
    expected = 50.0 * (1.0 - np.exp(-t / cfg.tau_a_s))
    assert np.max(np.abs(np.array(forces) - expected)) < 0.05 * 50.0


def test_large_demand_saturates_at_the_valve_flow():
    cfg = _held_piston_config(tau_a_s=0.02)
    sim = PneumaticRigSimulator(cfg)
    sim.apply(5000.0)
    sim.advance(cfg.period_s)
    assert sim._on_time_s[0] == cfg.period_s  # valve fully open the whole period
    assert sim.piston_force_N() < 5000.0 * (1 - math.exp(-cfg.period_s / cfg.tau_a_s))


def test_safe_state_drives_force_to_zero_then_closes_the_valves():
    cfg = _held_piston_config(tau_a_s=0.03)
    sim = PneumaticRigSimulator(cfg)
    for _ in range(20):
        sim.apply(200.0)
        sim.advance(cfg.period_s)
    assert sim.piston_force_N() > 150.0
    for _ in range(40):
        sim.apply(None)
        sim.advance(cfg.period_s)
    assert abs(sim.piston_force_N()) < 2.0
    assert sim._direction == (0, 0)


def test_piston_stays_in_the_stroke_under_a_strong_push():
    cfg = PneumaticRigConfig.from_profile(seed=3)
    sim = PneumaticRigSimulator(cfg, VoluntaryForce("constant", 2000.0))
    for _ in range(200):
        sim.apply(None)
        sim.advance(cfg.period_s)
        assert abs(sim.x_m) <= cfg.geometry.stroke_m / 2
    assert sim.x_m > 0.1


def test_measured_force_is_the_leg_impedance_force():
    cfg = PneumaticRigConfig.from_profile(force_noise_N=0.0)
    sim = PneumaticRigSimulator(cfg, VoluntaryForce("sine", 30.0, 1.0))
    for _ in range(30):
        sim.apply(100.0)
        sim.advance(cfg.period_s)
    x, v, force, *_ = sim.measure()
    expected = (
        sim.patient.force_N(sim.t_s)
        - cfg.leg_damping_N_s_per_m * sim.v_m_per_s
        - cfg.leg_stiffness_N_per_m * sim.x_m
        - cfg.leg_mass_kg * sim.a_m_per_s2
    )
    assert math.isclose(force, expected, rel_tol=1e-9)
