"""Simulated sessions, assisted (fuzzy OFAC) versus unassisted: muscle torque and EMG fall.

Offline, in-process: the simulator (nonlinear knee, stepper, patient, EMG
generator) and the controller, stepped at 1 kHz; the EMG through the
pipeline; Table 3's comparison of the two sessions per channel.
"""

from __future__ import annotations

import numpy as np
import pytest

from backend.assist.controller import KneeExoController, knee_design_params
from backend.assist.design import design
from backend.emg.pipeline import EmgPipelineConfig, EmgStream
from backend.emg.summary import compare_sessions, session_summary
from hardware.sim.knee_exo import KneeExoSimConfig, KneeExoSimulator, PatientModel

KNEE = knee_design_params()
SECONDS = 6.0


@pytest.fixture(scope="module")
def knee_design():
    return design(KNEE, 10.0, 0.3, edges_rad_s=(0.0, 3.73, 3.98, 10.0), exo=None)


def _session(knee_design, w, assisted):
    sim = KneeExoSimulator(KneeExoSimConfig(seed=5), PatientModel(frequency_rad_s=w, weakness=0.5))
    ctrl = None
    if assisted:
        ctrl = KneeExoController("active-assisted", KNEE, schedule=knee_design.schedule,
                                 fallback_gains=(knee_design.ofac.alpha, knee_design.ofac.beta))
    stream = EmgStream(EmgPipelineConfig(notch_hz=50.0))
    meas, emg = [], []
    for i in range(int(SECONDS * 1000)):
        m = sim.measure()
        sim.apply(ctrl.step(m) if ctrl else None)
        sim.advance(0.001)
        meas.append(m)
        if i % 100 == 99:  # the live path: 100-sample blocks through the streaming pipeline
            first, block = sim.read_emg()
            stream.push(block, first_index=first)
            emg.append(block)
    return np.array(meas), np.concatenate(emg, axis=1)


@pytest.mark.parametrize("w", [2.0, 3.8, 8.0])
def test_assisted_session_lowers_muscle_torque_and_emg(knee_design, w):
    mu, eu = _session(knee_design, w, False)
    ma, ea = _session(knee_design, w, True)
    keep = slice(2000, None)
    # The patient swings the same way with and without help ...
    assert np.ptp(ma[keep, 0]) == pytest.approx(np.ptp(mu[keep, 0]), rel=0.05)
    tau_u, tau_a = (float(np.sqrt(np.mean(m[keep, 7] ** 2))) for m in (mu, ma))
    assert tau_a < 0.8 * tau_u
    # ... and the EMG RMS falls in all three channels (Table 3's comparison).
    rows = compare_sessions(session_summary(eu, skip_s=2.0), session_summary(ea, skip_s=2.0))
    print(f"w = {w}: muscle torque RMS {tau_u:.2f} -> {tau_a:.2f} N m; EMG RMS reduction "
          + ", ".join(f"{r.name} {r.rms_reduction_pct:.0f} %" for r in rows))
    for r in rows:
        assert r.assisted.rms < r.unassisted.rms, r.name
        assert r.rms_reduction_pct > 20.0, r.name
        assert r.assisted.peak_envelope < r.unassisted.peak_envelope, r.name
