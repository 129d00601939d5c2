"""The session's controller is seed 002's eqs. 12, 15, 16 and 31."""

import numpy as np
import pytest
from scipy.signal import lfilter

from backend.session.admittance import AdmittanceController, AdmittanceGains, InnerPdGains


def test_matches_the_discrete_transfer_functions():
    T = 0.016
    gains = AdmittanceGains(K_ad_N_per_m=3000.0, C_ad_N_s_per_m=15.0, M_ad_kg=2.0)
    pd = InnerPdGains(Kp_N_per_m=20000.0, Kd_N_s_per_m=300.0)
    ctl = AdmittanceController(gains, pd, T)
    rng = np.random.default_rng(0)
    n = 400
    force, x, x_d, k = rng.normal(0, 20, n), rng.normal(0, 0.01, n), rng.normal(0, 0.01, n), rng.uniform(9e3, 11e3, n)
    out = [ctl.step(x_d_m=x_d[i], x_m=x[i], force_N=force[i], stiffness_N_per_m=k[i]) for i in range(n)]
    a0 = gains.M_ad_kg / T**2 + gains.C_ad_N_s_per_m / T + gains.K_ad_N_per_m
    a1 = -(2 * gains.M_ad_kg / T**2 + gains.C_ad_N_s_per_m / T)
    a2 = gains.M_ad_kg / T**2
    dx = lfilter([1.0], [a0, a1, a2], force)  # G_ad(z) of eq. 16
    np.testing.assert_allclose([o.delta_x_m for o in out], dx, rtol=1e-10, atol=1e-15)
    x_c = x_d + dx
    e = x_c - x
    bc1, bc2 = pd.Kp_N_per_m + pd.Kd_N_s_per_m / T, -pd.Kd_N_s_per_m / T
    u = k * x + lfilter([bc1, bc2], [1.0], e)  # eq. 31 with G_1(z) of eq. 12
    np.testing.assert_allclose([o.u_c_N for o in out], u, rtol=1e-10)


def test_x_c_is_clipped_to_the_limits():
    ctl = AdmittanceController(AdmittanceGains(10.0, 0.0), InnerPdGains(1e4, 0.0), 0.016, (-0.1, 0.1))
    assert ctl.step(x_d_m=0.0, x_m=0.0, force_N=100.0, stiffness_N_per_m=0.0).x_c_m == 0.1


@pytest.mark.parametrize("bad", [(-1.0, 1.0, 0.0), (float("nan"), 1.0, 0.0), (0.0, 0.0, 0.0)])
def test_bad_gains_are_refused(bad):
    with pytest.raises(ValueError):
        AdmittanceGains(*bad)


def test_a_failing_law_faults_the_session_instead_of_killing_the_loop():
    """The loop catches a law's bug, stops commanding and reports why."""
    from types import SimpleNamespace

    from backend.session.runner import SessionRunner, SessionState

    class BrokenLaw:
        def set_gains(self, gains):
            pass

        def control(self, values, t_s):
            raise ZeroDivisionError("bug")

    # No Zenoh session: only the control step is exercised, never start().
    runner = SessionRunner(
        session=None, site="s", device_id="d", period_s=0.016, law=BrokenLaw(), kind="pneumatic",
        channels=("t_s",), session_id="x",
    )
    runner._control(SimpleNamespace(values=(0.0,) * 6, seq=1, t_ns=0), 0.0)
    assert runner._stop_request == (SessionState.FAULTED, "controller error (ZeroDivisionError)")
    assert runner.stats.commands == 0
