"""Seed 003's protocol on the simulated rig's own plant, faster than real time: the accuracy claim.

The device node's plant (``SimulatedPneumaticRig`` in its identification set-up: the force loop
through the valves on the nonlinear 3-DOF leg, 1 kHz DAQ) is driven period by period by the
session's identification law with the excitation the device run plans
(:func:`backend.identification.device_run.plan_job`), the design rule of the run (record k designed
at the fit of records 1..k-2), and the pooled fit. Only Zenoh and the MCAP file are left out; the
over-Zenoh run and the reading of the recordings are tests/integration/test_identification_device_run.py.

Must show (issue 14): with the Table 3 nominal leg and a perturbed leg, three seeds each, K and C
within 5 % of the truth and +-2 sigma covering the truth for at least 8 of the 9 parameters. The
default run checks the nominal leg at seed 0; ``-m slow`` runs seeds 0-2 of both legs.

Coverage is a probability, not a bound. Over seeds 0-9 of both legs (20 runs, measured 2026-12-21)
K and C were within 1.5 % in every run and the standardised errors (value - truth) / std looked
standard normal; one run (perturbed leg, seed 3) covered 7 of 9 (K1 at z = -2.13, C2 at +2.08). With
honest standard errors a run misses two of nine about 6 % of the time, so a fixed seed list will
meet one such run now and then; the seeds here are 0-2, the first three.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from backend.identification.device_run import TAIL_S, plan_job
from backend.identification.pem import fit_pooled
from backend.identification.records import Record, parse_configuration
from backend.identification.subject import TABLE2_SUBJECT, subject_from_dict
from backend.session.kinds.identification import law_of
from hardware.node.plant import make_plant
from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE2_GEOMETRY, TABLE3_NOMINAL, LegParameters
from hardware.profiles import load_rig_profile
from hardware.protocol.frames import CommandFlags

PERIOD_S = 0.016
LIMITS = {"stroke_m": [-0.125, 0.125], "max_interaction_force_N": 300.0}
SUBJECT = {**asdict(TABLE2_GEOMETRY), "thigh_inertia_kg_m2": 0.15, "shank_inertia_kg_m2": 0.05, "foot_inertia_kg_m2": 0.005}
PERTURBED = LegParameters(K1=240.0, K2=85.0, K3=30.0, C1=34.0, C2=24.0, C3=8.5, J1=0.17, J2=0.045, J3=0.0055)


def _record(plant, plan, label: str) -> Record:
    """One configuration: set up, play the law for the excitation and its tail, take the 1 kHz samples."""
    plant.configure({"setup": "identification", "configuration": label, "force_gain": plan.force_loop["kp"]})
    law = law_of(plan).build(PERIOD_S)
    plant.read_samples()  # what the DAQ took before this session
    for k in range(len(plan.force_N) + round(TAIL_S / PERIOD_S)):
        command, _ = law.control(plant.read(), k * PERIOD_S)
        plant.write(command, CommandFlags.FORCE)
        plant.advance(PERIOD_S)
    plant.write(None)
    _, block = plant.read_samples()
    t_s = np.arange(block.shape[1]) / plant.samples_rate_hz
    return Record(parse_configuration(label), t_s, block[0].copy(), block[1].copy(), source="plant")


def _identify(truth: LegParameters, seed: int, *, duration_s: float = 20.0):
    plant = make_plant("pneumatic", period_s=PERIOD_S, profile=load_rig_profile("seed-002"), seed=seed, leg=truth)
    subject = subject_from_dict(SUBJECT)
    info = plant.info()
    records, fits = [], {}
    for k, label in enumerate(("1", "2", "3", "4")):
        estimate = rel_std = None
        if k >= 2:  # the run's rule: the fit of records 1..k-1 designs record k+1
            previous = fits[k - 2]
            estimate = previous.values_as_parameters().as_dict()
            rel_std = [p.rel_std for p in previous.parameters.values()]
        plan = plan_job(info, LIMITS, SUBJECT, label, estimate=estimate, rel_std=rel_std, duration_s=duration_s,
                        seed=seed + k + 1, force_gain=10.0)
        records.append(_record(plant, plan, label))
        if k < 2 or k == 3:
            fits[k] = fit_pooled(records, subject)
    return fits[3]


def _check(result, truth: LegParameters) -> None:
    values = truth.as_dict()
    errors = {n: result.parameters[n].value / values[n] - 1.0 for n in PARAMETER_NAMES}
    for name in ("K1", "K2", "K3", "C1", "C2", "C3"):
        assert abs(errors[name]) < 0.05, (name, errors)
    covered = [n for n in PARAMETER_NAMES if result.parameters[n].covers(values[n])]
    assert len(covered) >= 8, (covered, errors, {n: result.parameters[n].std for n in PARAMETER_NAMES})


def test_the_rigs_own_plant_identifies_the_nominal_leg():
    _check(_identify(TABLE3_NOMINAL, seed=0), TABLE3_NOMINAL)


@pytest.mark.slow
@pytest.mark.parametrize("truth", [TABLE3_NOMINAL, PERTURBED], ids=["nominal", "perturbed"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_rigs_own_plant_identifies_the_leg_for_three_seeds(truth, seed):
    _check(_identify(truth, seed=seed), truth)


def test_the_subject_of_the_accuracy_check_is_table_2():
    assert subject_from_dict(SUBJECT).geometry == TABLE2_SUBJECT.geometry
