"""The leg and cable model of seed 001 (eqs. 1-9, 19, 43) is consistent with its own mechanics."""

import math

import numpy as np
import pytest

from hardware.plants.cable_leg import (
    TABLE2_PATIENT,
    TABLE3_CABLES,
    CableGeometry,
    GeometryError,
    InnateTorqueModel,
    LegParameters,
    ReferenceMotion,
    attachment_points,
    cable_jacobian,
    cable_lengths,
    check_cable_geometry,
    coriolis_matrix,
    gravity_torque,
    innate_torque,
    inverse_dynamics,
    joint_positions,
    mass_matrix,
)

POSES = [(0.0, 0.0), (-0.3, 0.2), (-0.5, 0.4), (-1.047, 0.785), (0.2, 1.2), (-1.5, 0.1)]


def _energies(leg: LegParameters, theta, omega):
    """Kinetic and potential energy of the two links from first principles (point CoM + inertia)."""
    t1, t2 = theta
    w1, w2 = omega
    t3, w3 = t1 + t2, w1 + w2
    # CoM velocities of e(phi) = (-sin, -cos) links.
    v1 = leg.c1 * leg.l1_m * w1 * np.array([-math.cos(t1), math.sin(t1)])
    v2 = leg.l1_m * w1 * np.array([-math.cos(t1), math.sin(t1)]) + leg.c2 * leg.l2_m * w3 * np.array([-math.cos(t3), math.sin(t3)])
    i1 = leg.m1_kg * (leg.R1 * leg.l1_m) ** 2
    i2 = leg.m2_kg * (leg.R2 * leg.l2_m) ** 2
    kin = 0.5 * leg.m1_kg * v1 @ v1 + 0.5 * leg.m2_kg * v2 @ v2 + 0.5 * i1 * w1**2 + 0.5 * i2 * w3**2
    g = leg.gravity_m_per_s2
    y1 = -leg.c1 * leg.l1_m * math.cos(t1)
    y2 = -leg.l1_m * math.cos(t1) - leg.c2 * leg.l2_m * math.cos(t3)
    pot = leg.m1_kg * g * y1 + leg.m2_kg * g * y2
    return kin, pot


@pytest.mark.parametrize("theta", POSES)
def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(theta):
    # This is what fixes the factor 2 in M11 that eq. 3 prints as 1.
    M = mass_matrix(theta)
    h = 1e-4
    H = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            def ke(a, b):
                w = np.zeros(2)
                w[i] += a
                w[j] += b
                return _energies(TABLE2_PATIENT, theta, w)[0]
            H[i, j] = (ke(h, h) - ke(h, -h) - ke(-h, h) + ke(-h, -h)) / (4 * h * h)
    np.testing.assert_allclose(M, H, rtol=1e-6, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize("theta", POSES)
def test_gravity_is_the_gradient_of_the_potential(theta):
    h = 1e-6
    grad = []
    for j in range(2):
        tp, tm = np.array(theta, float), np.array(theta, float)
        tp[j] += h
        tm[j] -= h
        grad.append((_energies(TABLE2_PATIENT, tp, (0, 0))[1] - _energies(TABLE2_PATIENT, tm, (0, 0))[1]) / (2 * h))
    np.testing.assert_allclose(gravity_torque(theta), grad, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("theta", POSES)
def test_coriolis_terms_follow_from_the_mass_matrix(theta):
    # Lagrange: C' omega = Mdot omega - 1/2 d(omega^T M omega)/dtheta.
    omega = np.array([0.7, -1.3])
    h = 1e-6
    Mdot = (mass_matrix(np.array(theta) + h * omega) - mass_matrix(np.array(theta) - h * omega)) / (2 * h)
    dq = []
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        dq.append((omega @ mass_matrix(np.array(theta) + e) @ omega - omega @ mass_matrix(np.array(theta) - e) @ omega) / (2 * h))
    expected = Mdot @ omega - 0.5 * np.array(dq)
    np.testing.assert_allclose(coriolis_matrix(theta, omega) @ omega, expected, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("theta", POSES)
def test_jacobian_is_minus_the_derivative_of_the_cable_lengths(theta):
    h = 1e-7
    B = cable_jacobian(theta)
    for j in range(2):
        tp, tm = np.array(theta, float), np.array(theta, float)
        tp[j] += h
        tm[j] -= h
        np.testing.assert_allclose(B[j], -(cable_lengths(tp) - cable_lengths(tm)) / (2 * h), rtol=1e-6, atol=1e-8)


def test_table3_geometry_matches_the_papers_statements_at_rest():
    B = cable_jacobian((0.0, 0.0))
    # Cable 4 (front of the shin) is the only knee-extension (negative) cable and it pulls the thigh forward.
    assert B[1, 3] < 0 and all(B[1, i] >= -1e-12 for i in range(3))
    assert B[0, 3] < 0
    # The thigh cables 1 and 2 act on the hip only and resist hip flexion (positive torque).
    assert B[1, 0] == 0 and B[1, 1] == 0 and B[0, 0] > 0 and B[0, 1] > 0


def test_attachments_sit_on_the_links():
    theta = (-0.4, 0.9)
    joints = joint_positions(theta)
    on_axis = CableGeometry(w_m=(0.0, 0.0, 0.0, 0.0), d=(1.0, 0.5, 0.0, 1.0))
    a = attachment_points(theta, cables=on_axis)
    np.testing.assert_allclose(a[0], joints[1], atol=1e-12)  # thigh cable at d = 1: the knee
    np.testing.assert_allclose(a[1], 0.5 * joints[1], atol=1e-12)
    np.testing.assert_allclose(a[2], joints[1], atol=1e-12)  # shank cable at d = 0: the knee
    np.testing.assert_allclose(a[3], joints[2], atol=1e-12)  # at d = 1: the ankle
    # w moves the point off the axis by |w|, behind the limb for w > 0 (x is anterior).
    b = attachment_points((0.0, 0.0))
    assert b[0, 0] == pytest.approx(-0.1) and b[1, 0] == pytest.approx(0.1)


def test_singular_geometry_is_rejected():
    # Shank cables on the knee joint: no cable can produce knee torque, B has rank 1.
    bad = CableGeometry(d=(0.333, 0.667, 0.0, 0.0), w_m=(0.1, -0.1, 0.0, 0.0))
    with pytest.raises(GeometryError, match="singular cable geometry"):
        check_cable_geometry(bad, TABLE2_PATIENT, POSES)
    with pytest.raises(GeometryError, match="zero length"):
        cable_jacobian((0.0, 0.0), cables=CableGeometry(anchors_m=((0.0, -0.472 * 0.333 + 0.0), (-1, -2), (0.4, 2), (1, -2)),
                                                          w_m=(0.0, -0.1, 0.1, -0.1)))
    assert check_cable_geometry(TABLE3_CABLES, TABLE2_PATIENT, POSES) > 0.01


def test_innate_torque_is_zero_inside_the_range_and_pushes_back_beyond_it():
    model = InnateTorqueModel()
    assert innate_torque((-0.5, 0.8), (0.3, -0.2), model).tolist() == [0.0, 0.0]
    lo_k = model.knee_range_rad[0]
    below = innate_torque((-0.3, lo_k - 0.1), (0.0, 0.0), model)
    assert below[1] == pytest.approx(model.knee_stiffness_Nm_per_rad2 * 0.01)  # k * excess^2
    assert below[0] == 0.0
    above = innate_torque((model.hip_range_rad[1] + 0.1, 0.5), (0.0, 0.0), model)
    assert above[0] < 0  # pushes the hip back into flexion
    # Damping near the end: moving further out (omega2 < 0) meets a resisting (positive) torque.
    moving = innate_torque((-0.3, lo_k - 0.1), (0.0, -1.0), model)
    assert moving[1] > below[1]
    # Hamstrings: hip flexed, knee straight (theta3 below its threshold) -> hip extension and knee flexion.
    tissue = innate_torque((-1.6, 0.25), (0.0, 0.0), model)
    assert tissue[0] > 0 and tissue[1] > 0


def test_reference_motion_is_eq_43():
    r = ReferenceMotion()
    for t in (0.0, 0.3, 1.0, 1.7, 2.5):
        (a, b), (wa, wb), (aa, ab) = r.at(t)
        assert a == pytest.approx(-(math.pi / 6) * (1 - math.cos(math.pi * t)))
        assert b == pytest.approx((math.pi / 8) * (1 - math.cos(math.pi * t)))
        h = 1e-6
        assert wa == pytest.approx((r.at(t + h)[0][0] - r.at(t - h)[0][0]) / (2 * h), rel=1e-5, abs=1e-8)
        assert ab == pytest.approx((r.at(t + h)[1][1] - r.at(t - h)[1][1]) / (2 * h), rel=1e-5, abs=1e-6)
    # The hip goes 0 -> -60 deg, the knee 0 -> +45 deg (the digest's reading of eq. 43).
    (h_lo, h_hi), (k_lo, k_hi) = r.angle_range_rad()
    assert math.degrees(h_lo) == pytest.approx(-60.0) and math.degrees(k_hi) == pytest.approx(45.0)


def test_inverse_dynamics_at_rest_is_gravity_and_springs():
    theta = (-0.6, 0.5)
    tau = inverse_dynamics(theta, (0.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(tau, gravity_torque(theta) + np.array(theta) * 1.0, rtol=1e-12)


@pytest.mark.parametrize("bad", [dict(m1_kg=0.0), dict(l2_m=-1.0), dict(C1_Nms_per_rad=-0.1), dict(K2_Nm_per_rad=math.nan)])
def test_bad_leg_parameters_are_rejected(bad):
    with pytest.raises(ValueError):
        LegParameters(**bad)


def test_table3_cables_cannot_extend_the_knee_in_mid_cycle_of_eq43():
    """With the digest's reading of Table 3, every knee entry of B is >= 0 at the reference poses
    of t = 0.6 .. 1.4 s (hip flexed past about 40 deg): no cable gives knee-extension torque there,
    so a passive run along eq. 43 cannot hold the knee back (it overshoots; see the simulate
    metric reference_run_rms_tracking_error_rad). Near the start of the cycle cable 4 can.
    """
    ref = ReferenceMotion()
    for t in np.arange(0.6, 1.4001, 0.05):
        B = cable_jacobian(ref.at(float(t))[0])
        assert np.all(B[1] >= 0.0), t
    for t in (0.0, 0.2, 0.4, 1.6, 1.8):
        assert cable_jacobian(ref.at(t)[0])[1].min() < 0.0, t
