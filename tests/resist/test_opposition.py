"""backend/resist/opposition.py: the opposition shares and the reason for every sample not opposed."""

import numpy as np
import pytest

from backend.resist.opposition import LOSS_REASONS, OppositionError, opposition_summary


def test_each_loss_gets_exactly_one_reason_in_order():
    # One joint, 6 samples: opposed, late estimate, commanded sign, force limits, no patient torque, opposed.
    tau_p = np.array([[2.0], [-1.0], [-1.0], [-1.0], [0.0], [3.0]])
    tau_hat = np.array([[2.0], [1.0], [-1.0], [-1.0], [0.0], [3.0]])  # sample 1: still the old sign
    tau_d = np.array([[-1.0], [-0.5], [-0.2], [0.4], [0.0], [-1.0]])  # sample 2: the command has the patient's sign
    tau_c = np.array([[-1.0], [-0.5], [-0.2], [-0.1], [0.3], [-1.0]])  # sample 3: the cables could not follow
    s = opposition_summary(tau_p, tau_c, tau_d, tau_hat)
    assert s.samples == 6 and s.per_joint == (2 / 6,) and s.pooled == 2 / 6 and s.torque_vector == 2 / 6
    # A sample with tau_p = 0 is not opposed; its estimate agrees (0 = 0) and the command does not oppose.
    assert s.losses_per_joint == {"late_estimate": (1,), "commanded_sign": (2,), "force_limits": (1,)}
    assert sum(v[0] for v in s.losses_per_joint.values()) == round(s.samples * (1 - s.per_joint[0]))
    assert s.commanded_per_joint == (3 / 6,)
    assert s.estimate_sign_agreement_per_joint == (5 / 6,)
    assert s.sign_changes_per_joint == (3,)
    assert tuple(s.losses_per_joint) == LOSS_REASONS


def test_torque_vector_reading_weighs_the_larger_torque():
    # The hip's large torque is opposed, the knee's small one is not: per joint 50 %, vector 100 %.
    tau_p = np.array([[-20.0, 0.3], [-18.0, 0.2]])
    tau_c = np.array([[12.0, 0.1], [11.0, 0.05]])
    s = opposition_summary(tau_p, tau_c)
    assert s.per_joint == (1.0, 0.0) and s.pooled == 0.5 and s.torque_vector == 1.0
    assert s.losses_per_joint is None and s.commanded_per_joint is None


@pytest.mark.parametrize(
    "args, message",
    [
        ((np.zeros((3, 2)), np.zeros((4, 2))), "tau_cable_Nm has shape (4, 2)"),
        ((np.zeros(3), np.zeros(3)), "must have shape (n, joints)"),
        ((np.zeros((0, 2)), np.zeros((0, 2))), "n >= 1"),
        ((np.zeros((2, 2)), np.array([[0.0, np.nan], [0.0, 0.0]])), "non-finite"),
        ((np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 1))), "tau_commanded_Nm has shape"),
    ],
)
def test_arrays_that_cannot_be_compared_are_rejected(args, message):
    with pytest.raises(OppositionError, match=message.replace("(", r"\(").replace(")", r"\)")):
        opposition_summary(*args)
