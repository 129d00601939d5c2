"""What an identification session ran with, for its review (:func:`backend.identification.service.session_excitation`).

The metadata is what the session manager records for a device run's session (the plan's
``settings``, from a real plan on the simulated rig's info), the gains column what the pneumatic
kind stores of it; the run is the device run's row. Without the recording the row and the run
still give the configuration, the gain and the duration.
"""

from __future__ import annotations

from dataclasses import asdict
from types import SimpleNamespace

import pytest

from backend.identification.device_run import plan_job
from backend.identification.service import session_excitation
from backend.session.kinds import KINDS
from hardware.node.plant import make_plant
from hardware.plants.leg3dof import TABLE2_GEOMETRY
from hardware.profiles import load_rig_profile

LIMITS = {"stroke_m": [-0.125, 0.125], "max_interaction_force_N": 300.0}
SUBJECT = {**asdict(TABLE2_GEOMETRY), "thigh_inertia_kg_m2": 0.15, "shank_inertia_kg_m2": 0.05, "foot_inertia_kg_m2": 0.005}


@pytest.fixture(scope="module")
def settings():
    """What the session manager records of configuration 3's session (seed 3, 5 s, kp 8)."""
    info = make_plant("pneumatic", period_s=0.016, profile=load_rig_profile("seed-002"), seed=0).info()
    plan = plan_job(info, LIMITS, SUBJECT, "3", estimate=None, rel_std=None, duration_s=5.0, seed=3, force_gain=8.0)
    return {**plan.settings(seed=3, duration_s=5.0), "setup": {"name": "identification"}}


def _run(**over):
    row = dict(id=12, status="done", configurations=["2", "3"], session_ids=["s1", "s2"],
               result={"device": {"force_gain": 8.0, "duration_s": 5.0, "quality": [
                   {"configuration": "2", "fit_percent": 96.0, "session_id": "s1"},
                   {"configuration": "3", "fit_percent": 97.25, "session_id": "s2"}]}})
    return SimpleNamespace(**{**row, **over})


def test_a_recorded_session_shows_its_configuration_gain_and_design(settings):
    out = session_excitation(session_id="s2", metadata=settings, gains=KINDS["pneumatic"].stored(settings), run=_run())
    assert out["source"] == "recording"
    assert out["configuration"] == {"label": "3", "angles_deg": [100.0, 5.0, -110.0]}
    assert out["force_gain_kp"] == 8.0 and out["duration_s"] == 5.0 and out["seed"] == 3
    design = out["design"]
    assert set(design) == {"band_hz", "target_peak_m", "predicted_peak_m", "peak_force_N", "n_samples", "period_s"}
    assert design["band_hz"][0] < design["band_hz"][1] and design["target_peak_m"] == 0.01
    assert 0 < design["peak_force_N"] <= 300.0 and design["n_samples"] == round(5.0 / 0.016)
    loop = out["force_loop"]
    assert loop["kp_max"] > 8.0 and 0 < loop["force_pole_abs"] < 1 and loop["tau_a_s"] > 0 and loop["air_stiffness_N_per_m"] > 0
    assert out["limits"] == {"max_force_N": 300.0, "safe_band_m": 0.02, "stroke_m": [-0.125, 0.125]}
    assert out["run"] == {"identification_id": 12, "status": "done", "record": 2, "records": 2, "fit_percent": 97.25}


def test_without_its_recording_the_row_and_the_run_still_say_what_it_was(settings):
    out = session_excitation(session_id="s1", metadata=None, gains=KINDS["pneumatic"].stored(settings), run=_run())
    assert out["source"] == "session row"
    assert out["configuration"] == {"label": "2", "angles_deg": [90.0, 50.0, -90.0]}  # the run's first
    assert out["force_gain_kp"] == 8.0 and out["duration_s"] == 5.0 and out["seed"] is None
    assert out["design"] is None and out["force_loop"] is None and out["limits"] is None
    assert out["run"]["record"] == 1 and out["run"]["fit_percent"] == 96.0
    # A session of no known run, its recording gone: what the row kept (the gain) and nothing made up.
    alone = session_excitation(session_id="s9", metadata=None, gains={"identification": {"force_gain_kp": 10.0}}, run=None)
    assert (alone["configuration"], alone["force_gain_kp"], alone["duration_s"], alone["run"]) == (None, 10.0, None, None)
    failed = session_excitation(session_id="s2", metadata=None, gains=None, run=_run(status="failed", result={"device": {}}))
    assert failed["force_gain_kp"] is None and failed["run"]["status"] == "failed" and failed["run"]["fit_percent"] is None
