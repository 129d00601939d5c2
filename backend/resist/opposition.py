"""How often the cables oppose the patient (seed 001, Fig. 6c-d and the 99.7 % headline), and why not always.

Pure computation on per-sample arrays (no I/O). The paper plots, per joint, the
product ``sign(tau_p) * sign(tau_cable)`` (Fig. 6c-d) and reports that the
cables oppose the patient in 99.7 % of the motion time without saying how that
share is formed. :func:`opposition_summary` computes:

* ``torque_vector``, **the headline** (the CLI contract's
  ``opposition_fraction``): the share of samples with
  ``tau_p . tau_cable < 0``, i.e. the cables' joint-torque vector does negative
  power against the patient's torque vector (the cables do net work against
  the patient's effort at that instant). It is the one reading that makes "the
  robot opposes the patient" a statement about the whole leg, and the only one
  near the paper's 99.7 %; it is dominated by the joint with the larger torque
  (the hip's 8-24 N m against the knee's few N m), which is why the per-joint
  shares are always reported beside it;
* ``per_joint``: the share of samples with a product < 0 at each joint (hip,
  knee); a sample in which the patient applies no torque at a joint counts as
  not opposed there;
* ``pooled``: the same, both joints' (sample, joint) pairs pooled (the CLI's
  ``opposition_fraction_pooled``, the mean of the per-joint shares);
* the reason for every (sample, joint) pair that is *not* opposed, in this
  order, so the three counts add up to the losses:

  ``late_estimate``
      the law acted on a patient torque with the wrong sign (or none, at
      k = 0): eqs. 13-14 give tau_p_hat(k) from the sensors of sample k-1, so
      right after the patient's torque changes sign the law still opposes the
      old sign (pass the torque the law acted on, e.g. the one-step prediction
      of :class:`backend.resist.controller.ControllerConfig`'s
      ``lag_compensation="predict"``, to see what remains);
  ``commanded_sign``
      the estimate had the right sign but the commanded torque tau_d of
      eqs. 24-25 did not oppose the patient: the impedance terms (and, through
      M^-1, the other joint's torques) outweighed ``-alpha K_tau tau_p_hat``;
  ``force_limits``
      tau_d opposed the patient but the cable forces, held in
      ``[f_min, f_max]`` with steps of at most ``df_max`` (eqs. 27-29), could
      not produce a torque of that sign.

Examples
--------
>>> import numpy as np
>>> tau_p = np.array([[-2.0, 1.0], [-2.0, -1.0], [-2.0, -1.0]])
>>> tau_c = np.array([[1.0, -0.5], [1.0, -0.2], [1.0, 0.3]])
>>> s = opposition_summary(tau_p, tau_c)
>>> s.torque_vector, s.per_joint, s.pooled
(1.0, (1.0, 0.6666666666666666), 0.8333333333333334)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["OppositionError", "OppositionSummary", "opposition_summary", "LOSS_REASONS"]

#: The reasons a (sample, joint) pair is not opposed, in the order they are assigned.
LOSS_REASONS = ("late_estimate", "commanded_sign", "force_limits")


class OppositionError(ValueError):
    """Torque arrays that cannot be compared (shape, length, non-finite values)."""


@dataclass(frozen=True)
class OppositionSummary:
    """Shares of the samples in which the cables oppose the patient, and the reasons they do not.

    Attributes
    ----------
    samples : int
        Number of samples.
    torque_vector : float
        The headline: share of samples with ``tau_p . tau_cable < 0``.
    per_joint : tuple of float
        Share of samples with ``sign(tau_p) sign(tau_cable) < 0`` at each joint (hip, knee).
    pooled : float
        The per-joint reading with both joints' (sample, joint) pairs pooled.
    sign_changes_per_joint : tuple of int
        How often the patient's torque changes sign.
    commanded_per_joint : tuple of float or None
        Share in which tau_d opposes tau_p (needs ``tau_commanded``).
    estimate_sign_agreement_per_joint : tuple of float or None
        Share in which the patient torque the law acted on has tau_p's sign
        (needs ``tau_patient_hat_Nm``).
    losses_per_joint : dict or None
        ``{reason: (hip, knee)}`` counts of the samples not opposed, for each of
        :data:`LOSS_REASONS` (needs both optional arrays); they add up to
        ``samples * (1 - per_joint)``.
    """

    samples: int
    torque_vector: float
    per_joint: tuple
    pooled: float
    sign_changes_per_joint: tuple
    commanded_per_joint: tuple | None = None
    estimate_sign_agreement_per_joint: tuple | None = None
    losses_per_joint: dict | None = None


def _array(name: str, value, shape=None) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[0] < 1:
        raise OppositionError(f"{name} must have shape (n, joints) with n >= 1, got {a.shape}")
    if shape is not None and a.shape != shape:
        raise OppositionError(f"{name} has shape {a.shape}, tau_patient has {shape}")
    if not np.all(np.isfinite(a)):
        raise OppositionError(f"{name} holds non-finite values")
    return a


def opposition_summary(tau_patient_Nm, tau_cable_Nm, tau_commanded_Nm=None, tau_patient_hat_Nm=None) -> OppositionSummary:
    """Opposition shares and the reasons for every sample that is not opposed.

    Parameters
    ----------
    tau_patient_Nm : array_like, shape (n, joints)
        The patient's torque at each sample (tau_p).
    tau_cable_Nm : array_like, shape (n, joints)
        The cables' torque ``B(k) f(k)`` with the forces actually applied.
    tau_commanded_Nm : array_like, shape (n, joints), optional
        The law's command tau_d.
    tau_patient_hat_Nm : array_like, shape (n, joints), optional
        The patient torque the law acted on (eq. 18's tau_p_hat, or its
        prediction when the controller compensates the estimate's lag).

    Returns
    -------
    OppositionSummary

    Raises
    ------
    OppositionError
        Arrays of different shapes, empty, or with non-finite values.
    """
    tp = _array("tau_patient_Nm", tau_patient_Nm)
    tc = _array("tau_cable_Nm", tau_cable_Nm, tp.shape)
    sp = np.sign(tp)
    opposed = sp * np.sign(tc) < 0
    n = tp.shape[0]
    changes = tuple(int(v) for v in np.sum(sp[1:] != sp[:-1], axis=0))
    commanded = agreement = losses = None
    cmd_ok = est_ok = None
    if tau_commanded_Nm is not None:
        td = _array("tau_commanded_Nm", tau_commanded_Nm, tp.shape)
        cmd_ok = sp * np.sign(td) < 0
        commanded = tuple(float(v) for v in cmd_ok.mean(axis=0))
    if tau_patient_hat_Nm is not None:
        th = _array("tau_patient_hat_Nm", tau_patient_hat_Nm, tp.shape)
        est_ok = np.sign(th) == sp
        agreement = tuple(float(v) for v in est_ok.mean(axis=0))
    if cmd_ok is not None and est_ok is not None:
        lost = ~opposed
        late = lost & ~est_ok
        law = lost & est_ok & ~cmd_ok
        limits = lost & est_ok & cmd_ok
        losses = {name: tuple(int(v) for v in m.sum(axis=0)) for name, m in zip(LOSS_REASONS, (late, law, limits))}
    return OppositionSummary(
        samples=n,
        torque_vector=float(np.mean(np.sum(tp * tc, axis=1) < 0)),
        per_joint=tuple(float(v) for v in opposed.mean(axis=0)),
        pooled=float(opposed.mean()),
        sign_changes_per_joint=changes,
        commanded_per_joint=commanded,
        estimate_sign_agreement_per_joint=agreement,
        losses_per_joint=losses,
    )
