"""The zero-order TSK schedule."""

from __future__ import annotations

import numpy as np
import pytest

from backend.assist.fuzzy import TskSchedule

S = TskSchedule((0.0, 3.73, 3.98, 10.0), (0.025, 0.025), (1.003, 1.0015, 0.9998), (0.0007, 0.0012, 0.0014))


def test_memberships_partition_unity_and_cross_at_the_edges():
    w = np.linspace(0, 10, 2001)
    mu = S.memberships(w)
    np.testing.assert_allclose(mu.sum(axis=0), 1.0)
    assert (mu >= 0).all() and ((mu > 0).sum(axis=0) <= 2).all()
    np.testing.assert_allclose(S.memberships(3.73)[:2], [0.5, 0.5])
    np.testing.assert_allclose(S.memberships(3.98)[1:], [0.5, 0.5])
    assert S.gains(1.0) == (1.003, 0.0007) and S.gains(7.0) == (0.9998, 0.0014)


def test_scalar_and_array_evaluation_agree():
    w = np.linspace(0, 12, 997)
    a, b = S.evaluate(w)
    scalar = np.array([S.gains(float(x)) for x in w])
    np.testing.assert_allclose(scalar[:, 0], a, atol=1e-15)
    np.testing.assert_allclose(scalar[:, 1], b, atol=1e-15)


def test_support_is_where_the_membership_is_positive():
    assert S.support(0) == (0.0, pytest.approx(3.755))
    assert S.support(1) == (pytest.approx(3.705), pytest.approx(4.005))
    assert S.support(2) == (pytest.approx(3.955), 10.0)


@pytest.mark.parametrize("args, match", [
    (((0.0, 5.0, 4.0), (0.1,), (1, 1), (0, 0)), "strictly increasing"),
    (((0.0, 5.0, 10.0), (3.0,), (1, 1), (0, 0)), "half-width"),
    (((0.0, 5.0, 10.0), (0.1,), (1,), (0, 0)), "one alpha and beta per band"),
])
def test_bad_schedules_are_named(args, match):
    with pytest.raises(ValueError, match=match):
        TskSchedule(*args)


def test_round_trip_through_a_stored_design():
    import json

    from backend.assist.admittance import TABLE2_PARAMS
    from backend.assist.design import design

    r = design(TABLE2_PARAMS, 10.0, 0.3, exo=None)
    stored = json.loads(r.to_json())["membership"]
    assert TskSchedule.from_dict(stored) == r.schedule
    with pytest.raises(ValueError, match="not a TSK schedule"):
        TskSchedule.from_dict({"edges_rad_s": [0, 10]})
