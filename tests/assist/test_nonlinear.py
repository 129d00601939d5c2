"""Fig. 12: on the nonlinear human-exoskeleton model, fuzzy OFAC lowers the torque the patient needs.

The paper applies its fuzzy gains to the nonlinear model (Simulink, inverse
dynamics) along angle trajectories at w = 2, 3.8 and 8 rad/s, one in each of
its bands. Here: the gains are designed for the nonlinear model's own knee
(eq. 31-32 linearised from Table 1) with the paper's band edges, and the
torque of eq. 29 is computed by inverse dynamics along ``mean + A sin(w t)``
with the carriage moved by the controller law, against the unassisted case
(the spring never deflects).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.assist.controller import knee_design_params, ofac_command_m
from backend.assist.design import design
from hardware.plants.knee_exo import knee_torque_N_m

KNEE = knee_design_params()
PAPER_EDGES = (0.0, 3.73, 3.98, 10.0)


@pytest.fixture(scope="module")
def schedule():
    return design(KNEE, 10.0, 0.3, edges_rad_s=PAPER_EDGES, exo=None).schedule


def _torques(schedule, w, mean, amp, n=400):
    a, b = schedule.gains(w)

    def x_m(t):
        return ofac_command_m(mean + amp * math.sin(w * t), amp * w * math.cos(w * t), a, b)

    tu, ta, h = [], [], 1e-6
    for t in np.linspace(0, 2 * math.pi / w, n, endpoint=False):
        phi, phi_d, phi_dd = mean + amp * math.sin(w * t), amp * w * math.cos(w * t), -amp * w * w * math.sin(w * t)
        tu.append(knee_torque_N_m(phi, phi_d, phi_dd, None, None))
        xm = x_m(t)
        ta.append(knee_torque_N_m(phi, phi_d, phi_dd, xm, (x_m(t + h) - x_m(t - h)) / (2 * h)))
    return np.array(tu), np.array(ta)


@pytest.mark.parametrize("w", [2.0, 3.8, 8.0])
@pytest.mark.parametrize("mean, amp", [(0.0, 0.3), (0.4, 0.35)])
def test_fuzzy_ofac_needs_less_torque_than_unassisted(schedule, w, mean, amp, record_property):
    tu, ta = _torques(schedule, w, mean, amp)
    rms_u, rms_a = np.sqrt(np.mean(tu**2)), np.sqrt(np.mean(ta**2))
    peak_u, peak_a = np.abs(tu).max(), np.abs(ta).max()
    reduction = 1 - rms_a / rms_u
    record_property("rms_torque_reduction", round(float(reduction), 3))
    print(f"w = {w} rad/s, swing {mean}+-{amp} rad: RMS torque {rms_u:.3f} -> {rms_a:.3f} N m "
          f"({100 * reduction:.0f} % less), peak {peak_u:.3f} -> {peak_a:.3f} N m")
    assert rms_a < 0.8 * rms_u and peak_a < peak_u
