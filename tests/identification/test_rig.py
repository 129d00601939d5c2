"""The protocol on the simulated rig: excite, guard, record, pooled fit, suggestion; against a known truth."""

from __future__ import annotations

import numpy as np
import pytest

from backend.identification.rig import (
    ExcitationAborted,
    RigError,
    parameters_from_dict,
    run_configuration,
    run_identification,
)
from backend.identification.subject import TABLE2_SUBJECT
from hardware.plants.leg3dof import TABLE3_NOMINAL, LegParameters


@pytest.fixture(scope="module")
def four_configuration_run():
    events = []
    run = run_identification(TABLE3_NOMINAL, TABLE2_SUBJECT, configurations=["1", "2", "3", "4"], duration_s=3.0,
                             progress=events.append)
    return run, events


def test_a_four_configuration_run_recovers_k_and_c_of_the_truth_within_two_sigma(four_configuration_run):
    run, _ = four_configuration_run
    assert run.configurations == ["1", "2", "3", "4"]
    truth = TABLE3_NOMINAL.as_dict()
    for name in ("K1", "K2", "K3", "C1", "C2", "C3"):
        p = run.result.parameters[name]
        assert p.identifiable, (name, p)
        assert p.covers(truth[name], k=2.0), (name, p.value, p.std, truth[name])
        assert abs(p.value - truth[name]) < 0.05 * truth[name], (name, p.value)
    # every record is a real 1 kHz record of the designed length, well inside the guard's band
    for rec in run.records:
        assert rec.n_samples == 3000 and abs(rec.period_s - 1e-3) < 1e-12
        assert 0.005 < np.max(np.abs(rec.displacement_m)) < 0.015
    assert len(run.designs) == 4 and len(run.suggestions) == 4
    assert run.to_dict()["truth"] == truth


def test_progress_goes_record_by_record_through_exciting_and_fitting_with_live_samples(four_configuration_run):
    _, events = four_configuration_run
    overall = [e.overall for e in events]
    assert overall == sorted(overall) and overall[-1] == 1.0 and events[-1].stage == "done"
    for k in (1, 2, 3, 4):
        stages = [e.stage for e in events if e.record == k and e.stage != "done"]
        assert stages[0] == "exciting" and stages[-1] == "fitting" and "fitting" not in stages[: stages.index("fitting")]
    live = [e.live for e in events if e.live]
    assert live and all(len(x["t_s"]) == len(x["force_N"]) == len(x["displacement_m"]) > 0 for x in live)
    assert max(abs(d) for x in live for d in x["displacement_m"]) > 0.003  # the excitation, not noise
    assert events[-1].to_dict()["suggestion"] in {"1", "2", "3", "4"}


def test_without_a_list_the_run_starts_in_configuration_2_and_follows_the_suggestions():
    run = run_identification(TABLE3_NOMINAL, TABLE2_SUBJECT, n_records=2, duration_s=2.0)
    assert run.configurations[0] == "2"
    assert run.configurations[1] == run.suggestions[0]["configuration"]


def test_a_displacement_beyond_the_safe_limit_aborts_with_the_reason():
    # A leg twenty times softer than the nominal the first force is designed for:
    # the designed 1 cm becomes far more, and the guard stops it.
    soft = LegParameters.from_vector(TABLE3_NOMINAL.as_vector() * np.array([0.05] * 3 + [0.05] * 3 + [1.0] * 3))
    events = []
    with pytest.raises(ExcitationAborted) as aborted:
        run_identification(soft, TABLE2_SUBJECT, configurations=["2", "1"], duration_s=3.0, progress=events.append)
    exc = aborted.value
    assert exc.configuration == "2" and exc.record == 1 and abs(exc.displacement_m) > 0.02
    assert "beyond the safe limit of 20 mm" in str(exc) and "record 1, configuration 2" in str(exc)
    assert all(e.stage == "exciting" for e in events)  # nothing fitted after the abort


def test_run_configuration_stops_at_the_first_unsafe_sample_and_records_the_measured_signals():
    with pytest.raises(ExcitationAborted) as aborted:
        run_configuration(TABLE3_NOMINAL, TABLE2_SUBJECT, "3", np.full(2000, 400.0))
    assert 0 < aborted.value.sample < 2000 and 0.02 < abs(aborted.value.displacement_m) < 0.021
    rec = run_configuration(TABLE3_NOMINAL, TABLE2_SUBJECT, "3", np.zeros(500), displacement_noise_std_m=0.0, force_noise_std_N=0.0)
    assert np.all(rec.displacement_m == 0.0) and np.all(rec.force_N == 0.0)  # at rest in the pose's equilibrium


def test_bad_plans_and_truths_are_refused_by_name():
    with pytest.raises(RigError, match="duration_s must be at least 2 s"):
        run_identification(TABLE3_NOMINAL, TABLE2_SUBJECT, duration_s=1.0)
    with pytest.raises(RigError, match="configurations"):
        run_identification(TABLE3_NOMINAL, TABLE2_SUBJECT, configurations=["7"], duration_s=2.0)
    with pytest.raises(RigError, match="K1 must be a positive number"):
        parameters_from_dict({**TABLE3_NOMINAL.as_dict(), "K1": -1.0})
    with pytest.raises(RigError, match="unknown parameter"):
        parameters_from_dict({**TABLE3_NOMINAL.as_dict(), "K4": 1.0})
    with pytest.raises(RigError, match="force_N"):
        run_configuration(TABLE3_NOMINAL, TABLE2_SUBJECT, "1", np.array([0.0, np.nan]))
