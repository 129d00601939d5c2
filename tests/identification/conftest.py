"""Shared simulated records (the pooled nominal set is reused by several tests)."""

import pytest

from backend.identification.pem import fit_pooled
from backend.identification.subject import TABLE2_SUBJECT

from backend.identification.simulation import simulate_record
from hardware.plants.leg3dof import TABLE3_NOMINAL


@pytest.fixture(scope="session")
def nominal_records():
    """Four 20 s records at 1 kHz, one per Table 1 configuration, 1 cm, the paper's noise."""
    return [simulate_record(TABLE3_NOMINAL, c, seed=int(c)) for c in "1234"]


@pytest.fixture(scope="session")
def nominal_pooled(nominal_records):
    """The pooled nonlinear fit of :func:`nominal_records`."""
    return fit_pooled(nominal_records, TABLE2_SUBJECT)
