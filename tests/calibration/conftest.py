"""A relaxed and an effortful calibration manoeuvre on the in-process simulator,
as the state frames a device node publishes (backend/calibration/simulate.py)."""

from __future__ import annotations

import pytest

from backend.calibration.simulate import simulate_manoeuvre


@pytest.fixture(scope="session")
def relaxed_frames():
    return simulate_manoeuvre(seed=11, effort=False)


@pytest.fixture(scope="session")
def effort_frames():
    return simulate_manoeuvre(seed=11, effort=True)
