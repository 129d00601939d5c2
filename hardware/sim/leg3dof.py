"""Real-time simulator of the nonlinear 3-DOF leg of seed 003 pushed at the sole.

The physics is :mod:`hardware.plants.leg3dof` (eq. 2 with the Jacobian-transpose
force mapping), started at rest at the configuration's equilibrium (the springs'
rest angles hold the pose against gravity).  The actuator's vertical force is
held over each integration step (zero-order hold, like a rig's force loop).
Integration: the exponential time-differencing RK2 scheme (Cox and Matthews),
exact for the stiff linear part, second order for the nonlinear remainder; a
1 ms step (two evaluations of eq. 2 in Python floats) takes a small fraction
of a millisecond, so 1 kHz runs in real time.

Sensors: the foot's vertical displacement from the equilibrium (positive up)
and the force (positive up), each with white Gaussian noise.

Plant interface, as the device node expects: ``apply(force_N or None)``
(``None`` = safe state: no force, the leg settles back to its equilibrium),
``advance(duration_s)``, ``measure() -> (displacement_m, force_N, velocity_m_per_s)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hardware.plants.leg3dof import (
    TABLE2_GEOMETRY,
    TABLE3_NOMINAL,
    LegDynamics,
    LegGeometry,
    LegParameters,
    configuration_angles_rad,
    exponential_integrator_matrices,
    foot_position,
    linearize,
    rest_angles_for_pose,
)

__all__ = ["Leg3DofConfig", "Leg3DofSimulator"]


@dataclass(frozen=True)
class Leg3DofConfig:
    """A simulated patient's leg on the rig.

    Defaults: the paper's Table 2 subject with Table 3's nominal parameters in
    configuration 1.  The sensor noise levels are chosen (the paper gives
    none for the rig): 0.5 N on the load cell, 50 micrometres on the
    displacement (the rig's potentiometer, as in ``pneumatic_rig``).
    """

    geometry: LegGeometry = TABLE2_GEOMETRY
    params: LegParameters = TABLE3_NOMINAL
    pose_rad: tuple[float, float, float] = field(default_factory=lambda: tuple(configuration_angles_rad(1)))
    preload_N: float = 0.0
    displacement_noise_std_m: float = 5.0e-5
    force_noise_std_N: float = 0.5
    max_step_s: float = 0.001
    seed: int = 0

    def __post_init__(self) -> None:
        if len(self.pose_rad) != 3 or not all(math.isfinite(v) for v in self.pose_rad):
            raise ValueError("pose_rad must be three finite angles")
        if self.max_step_s <= 0 or self.displacement_noise_std_m < 0 or self.force_noise_std_N < 0:
            raise ValueError("max_step_s must be positive and the noise levels non-negative")


class Leg3DofSimulator:
    """The nonlinear leg behind the device-node plant interface.

    Examples
    --------
    >>> sim = Leg3DofSimulator(Leg3DofConfig(displacement_noise_std_m=0.0, force_noise_std_N=0.0))
    >>> sim.apply(50.0); sim.advance(1.0)
    >>> d, f, v = sim.measure()
    >>> 0.0 < d < 0.1 and f == 50.0
    True
    >>> sim.apply(None); sim.advance(5.0)
    >>> abs(sim.measure()[0]) < 1e-4
    True
    """

    def __init__(self, config: Leg3DofConfig | None = None):
        self.config = config = config or Leg3DofConfig()
        self._rng = np.random.default_rng(config.seed)
        self._pose = np.asarray(config.pose_rad, dtype=float)
        rest = rest_angles_for_pose(config.geometry, config.params, self._pose, preload_N=config.preload_N)
        self._dyn = LegDynamics(config.geometry, config.params, rest)
        self._lin = linearize(config.geometry, config.params, self._pose, preload_N=config.preload_N)
        self._y0 = float(foot_position(config.geometry, self._pose))
        self._lengths = tuple(float(v) for v in config.geometry.lengths_m)
        self._matrices: dict[float, tuple] = {}
        self.t_s = 0.0
        self.x = np.zeros(6)  # (q - q_eq, qd)
        self.force_N = 0.0
        self.safe_state = True

    def _step_matrices(self, h: float):
        key = round(h, 12)
        if key not in self._matrices:
            Phi, G1, G2 = exponential_integrator_matrices(self._lin.A, h)
            self._matrices[key] = (Phi, G1, G2, G1 @ self._lin.B[3:, 0])
        return self._matrices[key]

    def _remainder(self, x: np.ndarray, u: float) -> np.ndarray:
        p = self._pose
        acc = self._dyn.accelerations_scalar(
            (p[0] + x[0], p[1] + x[1], p[2] + x[2]), (x[3], x[4], x[5]), self.config.preload_N + u
        )
        return np.array(acc) - self._lin.A[3:] @ x - self._lin.B[3:, 0] * u

    # -- plant interface ---------------------------------------------------------
    def apply(self, force_N: float | None) -> None:
        """Set the actuator's vertical force on the sole (N, positive up); ``None`` = safe state (no force)."""
        if force_N is None:
            self.safe_state = True
            self.force_N = 0.0
            return
        if not math.isfinite(force_N):
            raise ValueError("force_N must be finite")
        self.safe_state = False
        self.force_N = float(force_N)

    def advance(self, duration_s: float) -> None:
        """Integrate the leg over ``duration_s`` with the present force held."""
        if duration_s <= 0:
            return
        n = max(1, math.ceil(duration_s / self.config.max_step_s - 1e-9))
        h = duration_s / n
        Phi, G1, G2, Bd = self._step_matrices(h)
        u = self.force_N
        x = self.x
        for _ in range(n):
            n0 = self._remainder(x, u)
            pred = Phi @ x + Bd * u + G1 @ n0
            x = pred + G2 @ (self._remainder(pred, u) - n0)
        self.x = x
        self.t_s += duration_s

    def _segment_angles(self) -> tuple[float, float, float]:
        p, x = self._pose, self.x
        a1 = float(p[0] + x[0])
        a2 = a1 + float(p[1] + x[1])
        return a1, a2, a2 + float(p[2] + x[2])

    def displacement_m(self) -> float:
        """True vertical displacement of the contact point from the equilibrium (m, positive up)."""
        l1, l2, l3 = self._lengths
        a1, a2, a3 = self._segment_angles()
        return -(l1 * math.sin(a1) + l2 * math.sin(a2) + l3 * math.sin(a3) - self._y0)

    def velocity_m_per_s(self) -> float:
        """True vertical velocity of the contact point (m/s, positive up)."""
        l1, l2, l3 = self._lengths
        a1, a2, a3 = self._segment_angles()
        w1 = float(self.x[3])
        w2 = w1 + float(self.x[4])
        w3 = w2 + float(self.x[5])
        return -(l1 * math.cos(a1) * w1 + l2 * math.cos(a2) * w2 + l3 * math.cos(a3) * w3)

    def measure(self) -> tuple[float, float, float]:
        """``(displacement_m, force_N, velocity_m_per_s)``; the first two with sensor noise."""
        c = self.config
        d = self.displacement_m() + (self._rng.normal(0.0, c.displacement_noise_std_m) if c.displacement_noise_std_m else 0.0)
        f = self.force_N + (self._rng.normal(0.0, c.force_noise_std_N) if c.force_noise_std_N else 0.0)
        return d, f, self.velocity_m_per_s()
