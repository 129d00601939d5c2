"""The 3-DOF leg of seed 003: model, linearisation, discretisation, simulators."""

import numpy as np
import pytest

from hardware.plants.leg3dof import (
    TABLE2_GEOMETRY,
    TABLE3_NOMINAL,
    TABLE4_SUBJECTS,
    TABLE8_GEOMETRIC_INERTIA,
    LegDynamics,
    LegParameters,
    configuration_angles_rad,
    discretize_zoh,
    equilibrium_estimate,
    equivalent_foot_impedance,
    exponential_integrator_matrices,
    foot_jacobian,
    foot_position,
    geometric_inertia_estimate,
    linearize,
    linearize_numerically,
    lti_state_filter,
    mass_matrix,
    rest_angles_for_pose,
    simulate_nonlinear,
    state_derivative,
    static_equilibrium,
)
from hardware.sim.leg3dof import Leg3DofConfig, Leg3DofSimulator

G, P = TABLE2_GEOMETRY, TABLE3_NOMINAL
T = 1e-3


def _band_force(n, seed, band_hz=(0.1, 5.0)):
    rng = np.random.default_rng(seed)
    spec = np.fft.rfft(rng.normal(size=n))
    f = np.fft.rfftfreq(n, T)
    spec[(f < band_hz[0]) | (f > band_hz[1])] = 0
    x = np.fft.irfft(spec, n)
    ramp = np.minimum(1.0, np.arange(n) / 300.0)
    return x / x.std() * ramp


def _scaled_force(config, peak_m, n=4000, seed=0):
    """A band-limited force whose linear response peaks at ``peak_m``."""
    lin = linearize(G, P, configuration_angles_rad(config))
    Ad, Bd = discretize_zoh(lin.A, lin.B, T)
    f = _band_force(n, seed)
    d = lti_state_filter(Ad, np.outer(f, Bd[:, 0])) @ lin.C[0]
    return f * peak_m / np.abs(d).max()


def test_standing_pose_and_jacobian():
    standing = np.radians([90.0, 0.0, -90.0])
    assert foot_position(G, standing) == pytest.approx(0.90)
    q = np.radians([110.0, 5.0, -100.0])
    h = 1e-7
    numeric = [(foot_position(G, q + h * e) - foot_position(G, q - h * e)) / (2 * h) for e in np.eye(3)]
    assert np.allclose(foot_jacobian(G, q), numeric, atol=1e-8)


def test_mass_matrix_is_symmetric_positive_definite_and_matches_kinetic_energy():
    q = configuration_angles_rad(4)
    M = mass_matrix(G, P.inertia, q)
    assert np.allclose(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # Kinetic energy from the CoM velocities, by finite differences of the CoM positions.
    qd = np.array([0.3, -0.7, 1.1])
    phi, phid = np.cumsum(q), np.cumsum(qd)
    a = G.levers()
    vel = np.stack([(a[i] * np.stack([-np.sin(phi), np.cos(phi)])) @ phid for i in range(3)])
    energy = 0.5 * np.sum(G.masses_kg * np.sum(vel**2, axis=1)) + 0.5 * np.sum(P.inertia * phid**2)
    assert 0.5 * qd @ M @ qd == pytest.approx(energy, rel=1e-12)


@pytest.mark.parametrize("config", [1, 2, 3, 4])
def test_rest_angles_make_the_pose_the_exact_equilibrium(config):
    q0 = configuration_angles_rad(config)
    rest = rest_angles_for_pose(G, P, q0)
    x0 = np.concatenate([q0, np.zeros(3)])
    assert np.max(np.abs(state_derivative(G, P, rest, x0, 0.0))) < 1e-12
    # The rest angles differ from the pose: gravity is really held by the springs.
    assert np.max(np.abs(rest - q0)) > 0.01


@pytest.mark.parametrize("config", [1, 2, 3, 4])
def test_linearisation_matches_finite_differences(config):
    q0 = configuration_angles_rad(config)
    lin = linearize(G, P, q0)
    A, B = linearize_numerically(G, P, q0)
    assert np.max(np.abs(A - lin.A)) < 1e-7 * np.max(np.abs(lin.A))
    assert np.max(np.abs(B - lin.B)) < 1e-7 * np.max(np.abs(lin.B))
    # Off the equilibrium (eq. 8 about any X0) and with a static preload too.
    rest = rest_angles_for_pose(G, P, q0) + np.array([0.05, -0.03, 0.04])
    lin2 = linearize(G, P, q0, rest_angles_rad=rest, preload_N=40.0)
    A2, B2 = linearize_numerically(G, P, q0, rest_angles_rad=rest, preload_N=40.0)
    assert np.max(np.abs(A2 - lin2.A)) < 1e-7 * np.max(np.abs(lin2.A))
    assert np.max(np.abs(B2 - lin2.B)) < 1e-7 * np.max(np.abs(lin2.B))
    assert np.all(np.linalg.eigvals(lin.A).real < 0)


def test_corrected_eq12_sign_finds_the_equilibrium_and_the_printed_one_does_not():
    q0 = configuration_angles_rad(1)
    rest = rest_angles_for_pose(G, P, q0) + 0.02
    exact = np.concatenate([static_equilibrium(G, P, rest, initial=q0), np.zeros(3)])
    corrected = equilibrium_estimate(G, P, q0, rest)
    lin = linearize(G, P, q0, rest_angles_rad=rest)
    printed = np.concatenate([q0, np.zeros(3)]) + np.linalg.solve(lin.A, state_derivative(G, P, rest, np.concatenate([q0, np.zeros(3)]), 0.0))
    err_corrected = np.max(np.abs(corrected - exact))
    err_printed = np.max(np.abs(printed - exact))
    assert err_corrected < 0.05 * np.max(np.abs(exact - np.concatenate([q0, np.zeros(3)])))
    assert err_printed > 10 * err_corrected


def test_static_compliance_matches_exact_equilibrium_under_a_small_force():
    q0 = configuration_angles_rad(2)
    rest = rest_angles_for_pose(G, P, q0)
    force = 2.0

    def displacement(f):
        q = static_equilibrium(G, P, rest, force_N=f, initial=q0)
        return -(foot_position(G, q) - foot_position(G, q0))

    z = equivalent_foot_impedance(G, P, q0)
    # The central difference cancels the quadratic (nonlinear) part: the slope is the linear compliance.
    slope = (displacement(force) - displacement(-force)) / (2 * force)
    assert slope == pytest.approx(1.0 / z.stiffness_N_per_m, rel=1e-4)
    assert displacement(force) > 0  # pushed up, the foot goes up


def test_zoh_equals_eq14_formula():
    lin = linearize(G, P, configuration_angles_rad(3))
    Ad, Bd = discretize_zoh(lin.A, lin.B, T)
    from scipy.linalg import expm

    assert np.allclose(Ad, expm(lin.A * T), rtol=1e-12, atol=1e-14)
    formula = (expm(lin.A * T) - np.eye(6)) @ np.linalg.solve(lin.A, lin.B)
    assert np.allclose(Bd, formula, rtol=1e-8, atol=1e-15)


def test_exponential_integrator_matrices_integrate_a_first_order_hold_exactly():
    lin = linearize(G, P, configuration_angles_rad(1))
    Phi, G1, G2 = exponential_integrator_matrices(lin.A, T)
    w0, w1 = np.array([1.0, -2.0, 0.5]), np.array([0.2, 0.4, -1.0])
    # Reference: fine RK4 of xdot = A x + E w(t) with w linear over the step.
    E = np.vstack([np.zeros((3, 3)), np.eye(3)])
    x = np.zeros(6)
    n = 2000
    h = T / n
    for k in range(n):
        t = k * h

        def f(xx, tt):
            return lin.A @ xx + E @ (w0 + (w1 - w0) * tt / T)

        k1 = f(x, t); k2 = f(x + h / 2 * k1, t + h / 2); k3 = f(x + h / 2 * k2, t + h / 2); k4 = f(x + h * k3, t + h)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(G1 @ w0 + G2 @ (w1 - w0), x, rtol=1e-8, atol=1e-14)


def test_lti_state_filter_matches_the_plain_recursion():
    lin = linearize(G, P, configuration_angles_rad(2))
    Ad, Bd = discretize_zoh(lin.A, lin.B, T)
    w = np.outer(_band_force(1500, 3), Bd[:, 0])
    x = np.zeros(6)
    ref = []
    for k in range(1500):
        ref.append(x)
        x = Ad @ x + w[k]
    assert np.allclose(lti_state_filter(Ad, w), np.array(ref), rtol=1e-9, atol=1e-15)


def test_whole_record_nonlinear_simulation_agrees_with_independent_rk4():
    force = _scaled_force(1, 0.01, n=2500)
    fast = simulate_nonlinear(G, P, configuration_angles_rad(1), force, T)
    rk4 = simulate_nonlinear(G, P, configuration_angles_rad(1), force, T, method="rk4", substeps=4)
    etd2 = simulate_nonlinear(G, P, configuration_angles_rad(1), force, T, method="etd2")
    assert np.max(np.abs(fast - rk4)) < 5e-6  # 5 micrometres on a 1 cm motion
    assert np.max(np.abs(fast - etd2)) < 1e-7


def test_linearisation_error_at_1_cm_is_within_the_papers_figure_8():
    """Paper (Fig. 8, configuration 1): mean about 0.15 mm, max 0.3 mm for a 1 cm foot motion."""
    report = {}
    for config in (1, 2, 3, 4):
        force = _scaled_force(config, 0.01, n=20000, seed=config)
        d_nl, d_lin = simulate_nonlinear(G, P, configuration_angles_rad(config), force, T, return_linear=True)
        err = np.abs(d_nl - d_lin)
        report[config] = (1e3 * err.mean(), 1e3 * err.max(), 1e3 * np.abs(d_nl).max())
    print("linearisation error (mean mm, max mm, peak motion mm):", {k: tuple(round(v, 3) for v in t) for k, t in report.items()})
    mean1, max1, peak1 = report[1]
    assert 9.0 < peak1 < 11.0
    assert mean1 <= 0.15 and max1 <= 0.30
    assert all(m <= 0.15 and x <= 0.45 for m, x, _ in report.values())
    # ... and the error really is the nonlinearity: it shrinks quadratically with the amplitude.
    small = _scaled_force(1, 0.002, n=20000, seed=1)
    d_nl, d_lin = simulate_nonlinear(G, P, configuration_angles_rad(1), small, T, return_linear=True)
    assert 1e3 * np.abs(d_nl - d_lin).max() < max1 / 15


def test_fast_dynamics_matches_the_matrix_form():
    rest = rest_angles_for_pose(G, P, configuration_angles_rad(1))
    dyn = LegDynamics(G, P, rest)
    rng = np.random.default_rng(1)
    q, qd, f = rng.normal(size=(6, 3)), rng.normal(size=(6, 3)), rng.normal(size=6) * 30
    vec = dyn.accelerations(q, qd, f)
    for i in range(6):
        # Matrix form: L^T (H L qdd + centripetal) = torques.
        phi, phid = np.cumsum(q[i]), np.cumsum(qd[i])
        h, b = G.inertia_coefficients()
        h = h + np.diag(P.inertia)
        L = np.tril(np.ones((3, 3)))
        d = phi[:, None] - phi[None, :]
        rhs = (np.cos(phi) * (9.81 * b - f[i] * G.lengths_m) - (h * np.sin(d)) @ phid**2) @ L - P.damping * qd[i] - P.stiffness * (q[i] - rest)
        ref = np.linalg.solve(L.T @ (h * np.cos(d)) @ L, rhs)
        assert np.allclose(vec[i], ref, rtol=1e-10, atol=1e-9)
        assert np.allclose(dyn.accelerations_scalar(tuple(q[i]), tuple(qd[i]), float(f[i])), ref, rtol=1e-10, atol=1e-9)


def test_geometric_inertia_estimates_are_near_table8():
    for subject, table in TABLE8_GEOMETRIC_INERTIA.items():
        est = geometric_inertia_estimate(TABLE4_SUBJECTS[subject])
        rel = np.abs(est / np.array(table) - 1)
        assert np.all(rel[:2] < 0.20), (subject, rel)  # thigh and shank
        assert rel[2] < 0.40, (subject, rel)  # the foot's "effective length" is not Winter's


def test_equivalent_impedance_of_table5_subject1_is_near_the_papers_1dof_fit():
    """Paper (subject 1, configuration 1): M_eq 18.1 kg, C_eq 211 N s/m, K_eq 1987 N/m from measured data.

    Ours is the 3-DOF model of Table 5's identified joint values seen at the
    foot; the 1-DOF fit saw the real leg, so only the magnitudes can agree.
    """
    table5 = LegParameters(251.7, 130.3, 35.2, 29.2, 12.1, 7.8, 0.142, 0.058, 0.007)
    z = equivalent_foot_impedance(TABLE4_SUBJECTS[1], table5, configuration_angles_rad(1), band_hz=(0.0, 2.0))
    print("equivalent of Table 5 subject 1 config 1:", z)
    assert 0.6 < z.stiffness_N_per_m / 1987 < 1.2
    assert 0.8 < z.damping_N_s_per_m / 211 < 2.0
    assert 0.3 < z.mass_kg / 18.1 < 1.5


def test_simulator_follows_the_model_and_has_a_safe_state():
    force = _scaled_force(1, 0.01, n=2500)
    sim = Leg3DofSimulator(Leg3DofConfig(displacement_noise_std_m=0.0, force_noise_std_N=0.0))
    out = []
    for f in force:
        out.append(sim.measure()[0])
        sim.apply(float(f))
        sim.advance(T)
    ref = simulate_nonlinear(G, P, configuration_angles_rad(1), force, T)
    assert np.max(np.abs(np.array(out) - ref)) < 1e-7
    # A coarser call (10 ms per advance) integrates in 1 ms steps: same physics.
    sim.apply(None)
    assert sim.safe_state and sim.force_N == 0.0
    for _ in range(600):
        sim.advance(0.01)
    d, f, v = sim.measure()
    assert abs(d) < 1e-5 and abs(v) < 1e-5 and f == 0.0


def test_simulator_sensor_noise():
    sim = Leg3DofSimulator(Leg3DofConfig(displacement_noise_std_m=1e-4, force_noise_std_N=0.5, seed=3))
    sim.apply(0.0)
    readings = np.array([sim.measure() for _ in range(4000)])
    assert readings[:, 0].std() == pytest.approx(1e-4, rel=0.1)
    assert readings[:, 1].std() == pytest.approx(0.5, rel=0.1)
    with pytest.raises(ValueError):
        sim.apply(float("nan"))
