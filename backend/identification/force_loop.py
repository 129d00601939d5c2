"""Stability of the pneumatic rig's inner force loop on the patient's leg (identification set-up).

In seed 003's set-up the cylinder pushes on the sole and the command carries a
force reference ``r`` (``CommandFlags.FORCE``). Once per control period ``T``
(the rig's 16 ms PWM period) the device reads its load cell and sets the
valves' force target ``target = r + kp (r - F)``; within the period the force
follows it through the valves-and-chamber lag of seed 002 (``G2 = 1/(tau_a s +
1)``) and loses ``k_air`` per metre the foot rises (the piston moving out
expands chamber 1):

    dF/dt = (target - F) / tau_a - k_air * v_foot

The leg is the 3-DOF model linearised at the configuration (eqs. 8-13). The
discrete closed loop (the force state and the leg's six, the target held over
each period, ``r = 0``) is checked as the admittance gains are
(:mod:`backend.stability`): its spectral radius must be below one. The leg's
own slow modes sit close to one whatever ``kp`` is (a force source does not
change the leg's dynamics), so the margin reported is that of the force loop's
mode, the eigenvalue ``kp`` moves, and the stable gains form an interval
``[0, kp_max)`` found by bisection.

Pure computation (numpy, scipy): the hardware simulator
(:mod:`hardware.sim.force_loop_rig`) integrates the same equations.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import eig as scipy_eig
from scipy.linalg import expm

from hardware.plants.leg3dof import LegGeometry, LegParameters, linearize

__all__ = [
    "ForceLoop",
    "ForceLoopVerdict",
    "DEFAULT_FORCE_GAIN",
    "MAX_FORCE_SPECTRAL_RADIUS",
    "closed_loop_matrix",
    "check_force_gain",
    "force_loop_of",
]

#: The force-loop gain a run uses unless told otherwise. With the seed-002 rig
#: (T = 16 ms, tau_a = 0.2 s: a = exp(-T/tau_a) = 0.92) the lag alone puts the
#: force mode at a - (1 - a) kp: kp = 10 moves it to about 0.15, so the force
#: settles within two periods (it follows references up to about 8 Hz) with
#: half the gain of the stability bound (about 25) in reserve against the
#: sampled loop's noise gain (kp times the load cell's).
DEFAULT_FORCE_GAIN = 10.0
#: The force mode's eigenvalue must stay this far inside the unit circle (the
#: admittance check's 0.98 of ``hardware/profiles/seed-002.json``).
MAX_FORCE_SPECTRAL_RADIUS = 0.98


@dataclass(frozen=True)
class ForceLoop:
    """The device's force loop, as its info announces it (``setup.force_loop``)."""

    kp: float
    tau_a_s: float
    air_stiffness_N_per_m: float
    period_s: float

    def __post_init__(self):
        for name in ("tau_a_s", "period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.kp) and self.kp >= 0):
            raise ValueError(f"force gain kp must be a number >= 0, got {self.kp!r}")
        if not (math.isfinite(self.air_stiffness_N_per_m) and self.air_stiffness_N_per_m >= 0):
            raise ValueError(f"air_stiffness_N_per_m must be a number >= 0, got {self.air_stiffness_N_per_m!r}")


def force_loop_of(parameters: dict, *, kp: float | None = None) -> ForceLoop:
    """A :class:`ForceLoop` from a device's ``force_loop`` parameters (``kp`` overridden if given).

    Examples
    --------
    >>> force_loop_of({"kp": 3.0, "tau_a_s": 0.2, "air_stiffness_N_per_m": 1e4, "period_s": 0.016}, kp=10.0).kp
    10.0
    """
    return ForceLoop(
        kp=float(parameters.get("kp", DEFAULT_FORCE_GAIN) if kp is None else kp),
        tau_a_s=float(parameters["tau_a_s"]),
        air_stiffness_N_per_m=float(parameters["air_stiffness_N_per_m"]),
        period_s=float(parameters["period_s"]),
    )


def _open_loop(loop: ForceLoop, geometry: LegGeometry, params: LegParameters, pose_rad) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation of the leg and the force state, input = the valves' target."""
    lin = linearize(geometry, params, np.asarray(pose_rad, dtype=float))
    n = lin.A.shape[0]
    A = np.zeros((n + 2, n + 2))  # the leg, the force, the held target (for the ZOH)
    A[:n, :n] = lin.A
    A[:n, n] = lin.B[:, 0]
    # v_foot = C applied to the joint velocities (C's angle row moved to the velocity columns).
    v_row = np.zeros(n)
    v_row[3:] = lin.C[0, :3]
    A[n, :n] = -loop.air_stiffness_N_per_m * v_row
    A[n, n] = -1.0 / loop.tau_a_s
    A[n, n + 1] = 1.0 / loop.tau_a_s
    E = expm(A * loop.period_s)
    return E[: n + 1, : n + 1], E[: n + 1, n + 1]


def closed_loop_matrix(loop: ForceLoop, geometry: LegGeometry, params: LegParameters, pose_rad) -> np.ndarray:
    """The discrete closed loop's matrix (state: the leg's six, then the force), ``r = 0``."""
    Phi, gamma = _open_loop(loop, geometry, params, pose_rad)
    closed = Phi.copy()
    closed[:, -1] -= loop.kp * gamma  # target = -kp F when r = 0
    return closed


@dataclass(frozen=True)
class ForceLoopVerdict:
    """Whether a force gain is stable on this leg in this configuration, and by how much.

    ``force_pole_abs``: the magnitude of the force mode's eigenvalue;
    ``spectral_radius``: of the whole closed loop (the leg's slow modes
    included); ``kp_max``: the gain where the loop would lose stability;
    ``nearest_stable_kp``: for a refused gain, the largest one within the margin.
    """

    ok: bool
    kp: float
    force_pole_abs: float
    spectral_radius: float
    kp_max: float
    nearest_stable_kp: float | None
    reason: str | None

    def to_dict(self) -> dict:
        return asdict(self)


def _force_pole(Phi: np.ndarray, gamma: np.ndarray, kp: float) -> tuple[float, float]:
    """``(|force mode|, spectral radius)`` of the closed loop at gain ``kp``.

    The force mode is the eigenvalue the force state participates in most
    (participation factor ``|l_i[F] r_i[F]|`` with ``l_i . r_i = 1``: free of the
    states' units).
    """
    closed = Phi.copy()
    closed[:, -1] -= kp * gamma
    eig, left, right = scipy_eig(closed, left=True, right=True)
    participation = np.abs(left[-1, :].conj() * right[-1, :] / np.einsum("ij,ij->j", left.conj(), right))
    return float(abs(eig[int(np.argmax(participation))])), float(np.max(np.abs(eig)))


def check_force_gain(loop: ForceLoop, geometry: LegGeometry, params: LegParameters, pose_rad,
                     *, max_spectral_radius: float = MAX_FORCE_SPECTRAL_RADIUS) -> ForceLoopVerdict:
    """Is ``loop.kp`` stable with a margin on this leg in this pose?

    Stable: the closed loop's spectral radius is below one and the force
    mode's eigenvalue within ``max_spectral_radius``.

    Examples
    --------
    >>> from hardware.plants.leg3dof import TABLE2_GEOMETRY, TABLE3_NOMINAL, configuration_angles_rad
    >>> loop = ForceLoop(kp=10.0, tau_a_s=0.2, air_stiffness_N_per_m=1e4, period_s=0.016)
    >>> v = check_force_gain(loop, TABLE2_GEOMETRY, TABLE3_NOMINAL, configuration_angles_rad(2))
    >>> v.ok, v.force_pole_abs < 0.5, 20.0 < v.kp_max < 30.0
    (True, True, True)
    >>> check_force_gain(ForceLoop(40.0, 0.2, 1e4, 0.016), TABLE2_GEOMETRY, TABLE3_NOMINAL, configuration_angles_rad(2)).ok
    False
    """
    Phi, gamma = _open_loop(loop, geometry, params, pose_rad)

    def margin_ok(kp: float) -> bool:
        pole, radius = _force_pole(Phi, gamma, kp)
        return radius < 1.0 and pole <= max_spectral_radius

    def stable(kp: float) -> bool:
        return _force_pole(Phi, gamma, kp)[1] < 1.0

    def bisect(ok, lo: float, hi: float) -> float:
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        return lo

    pole, radius = _force_pole(Phi, gamma, loop.kp)
    hi = 1.0
    while stable(hi) and hi < 1e4:
        hi *= 2.0
    kp_max = bisect(stable, 0.0, hi)
    ok = radius < 1.0 and pole <= max_spectral_radius
    nearest = None
    reason = None
    if not ok:
        # Rounded down, so the gain named passes the check it is offered by.
        nearest = math.floor(bisect(margin_ok, 0.0, kp_max) * 1000.0) / 1000.0 if margin_ok(0.0) else None
        reason = (f"the rig's force control would not hold steady with gain kp = {loop.kp:g} on this leg: it is outside "
                  f"the force loop's stable region (force mode |z| = {pole:.3f}, at most {max_spectral_radius:g}; "
                  f"the loop is lost at kp = {kp_max:.1f})")
    return ForceLoopVerdict(ok=ok, kp=float(loop.kp), force_pole_abs=round(pole, 6), spectral_radius=round(radius, 6),
                            kp_max=round(kp_max, 3), nearest_stable_kp=nearest, reason=reason)
