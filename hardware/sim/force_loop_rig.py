"""The servo-pneumatic rig's cylinder in force control on the 3-DOF leg (seed 003's identification set-up).

The cylinder stands vertical under the sole of the nonlinear 3-DOF leg
(:mod:`hardware.sim.leg3dof`, hip fixed, in one of Table 1's configurations).
The measured vertical force is the identification's input, the foot's
displacement its output.  Pure physics: no Zenoh, no threads.

Model
-----
*Inner force loop (the device's firmware).*  At the start of every control
period T (the rig's 16 ms) the firmware reads the load cell, ``F_meas`` (the
newest 1 kHz sample's force, the same sensor the DAQ samples), and sets the
valves' force target for the period::

    target = r + kp * (r - F_meas)

with ``r`` the reference of the latest command [N, positive up, on the sole]
and ``kp`` the force-loop gain (dimensionless).  The target is limited to the
cylinder's capacity, +-``max_force_N`` (1100 N at about 6 bar, seed 002).  In
the safe state (``r`` is ``None``) the target is 0: the valves vent towards no
force.

*Valves, chamber and air.*  Within the period, at 1 ms substeps h::

    dF/dt = (target - F) / tau_a - k_air * v_foot

``tau_a`` is the valves-and-chamber lag of seed 002's G2 = 1/(tau_a s + 1)
(the rig profile's ``tau_a_s``); ``k_air`` is the cylinder's air stiffness
(the profile's ``nominal_stiffness_N_per_m``): the foot moving up expands
chamber 1 and drops the force.  Each substep integrates this exactly with the
foot velocity held at its value at the substep's start (semi-implicit
coupling: the 10 kN/m air spring stays stable at 1 ms against a leg whose foot
stiffness is about 1 kN/m).

*Leg.*  A :class:`~hardware.sim.leg3dof.Leg3DofSimulator` in the
configuration's pose, with the patient's :class:`LegParameters` and Table 2's
geometry, started at rest at its equilibrium.  Each substep: F is updated
first, then applied to the sole and held over the next millisecond (apply,
then advance 1 ms), so the force recorded with a sample is the force the leg
feels over the millisecond after it (the convention of the identification's
records, :func:`backend.identification.rig.run_configuration`).

What the model implies: at rest (v_foot = 0) the force settles exactly at
``r`` for any ``kp`` (G2 has unit DC gain and ``r`` is fed forward); the gain
speeds the loop up (per period the error shrinks by ``a - kp (1 - a)``,
``a = exp(-T / tau_a)``, when the foot is still) and divides the force lost
to a foot moving at velocity v, ``k_air tau_a v``, by about ``1 + kp``.  The
per-period factor leaves the unit circle for ``kp > (1 + a) / (1 - a)``
(about 24 with tau_a = 0.2 s, T = 16 ms): the backend checks the loop's
stability from :meth:`ForceLoopRig.force_loop_parameters`.

Sensors (1 kHz DAQ): ``force_N = F + load-cell noise`` (0.5 N std) and
``displacement_m`` = the leg's measured foot displacement (the leg
simulator's own noise, 50 micrometres std), kept in a bounded buffer that
:meth:`ForceLoopRig.read_samples` drains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hardware.plants.leg3dof import TABLE1_CONFIGURATIONS_DEG, TABLE2_GEOMETRY, TABLE3_NOMINAL, LegGeometry, LegParameters
from hardware.sim.leg3dof import Leg3DofConfig, Leg3DofSimulator

__all__ = ["ForceLoopRigConfig", "ForceLoopRig", "SAMPLE_CHANNELS", "SAMPLE_UNITS", "parse_configuration"]

#: The channels of a sample block, in row order.
SAMPLE_CHANNELS = ("force_N", "displacement_m")
SAMPLE_UNITS = ("N", "m")


def parse_configuration(text: str | int) -> tuple[str, tuple[float, float, float]]:
    """A leg configuration: ``"1"``..``"4"`` (Table 1) or ``"custom:th1,th2,th3"`` (degrees).

    The same labels as the backend's identification records.

    Returns
    -------
    label : str
        The configuration as given (stripped), e.g. ``"2"`` or ``"custom:95,20,-95"``.
    angles_deg : tuple of 3 float
        Joint angles (theta1, theta2, theta3) [deg].

    Raises
    ------
    ValueError
        Neither a Table 1 number nor three finite custom angles with theta1 in (0, 180) deg.

    Examples
    --------
    >>> parse_configuration("3")
    ('3', (100.0, 5.0, -110.0))
    >>> parse_configuration("custom:95,20,-95")
    ('custom:95,20,-95', (95.0, 20.0, -95.0))
    """
    raw = str(text).strip() if isinstance(text, (str, int)) and not isinstance(text, bool) else None
    if raw in {"1", "2", "3", "4"}:
        return raw, tuple(float(v) for v in TABLE1_CONFIGURATIONS_DEG[int(raw)])
    if raw is not None and raw.startswith("custom:"):
        try:
            angles = tuple(float(p) for p in raw[len("custom:"):].split(","))
        except ValueError:
            angles = ()
        if len(angles) != 3 or not all(math.isfinite(a) for a in angles):
            raise ValueError(f"configuration {raw!r}: custom needs three angles in degrees, e.g. custom:95,20,-95")
        if not 0.0 < angles[0] < 180.0:
            raise ValueError(f"configuration {raw!r}: theta1 must be within (0, 180) degrees (the leg below the hip)")
        return raw, angles
    raise ValueError(f"configuration {text!r}: expected 1-4 (Table 1) or custom:th1,th2,th3 (degrees)")


@dataclass(frozen=True)
class ForceLoopRigConfig:
    """The identification set-up: the leg's pose and truth, the force loop, the sensors.

    The defaults are seed 002's rig profile (``tau_a_s`` = 0.2 s, air stiffness
    10 kN/m, T = 16 ms) and the leg's noise levels of :class:`Leg3DofConfig`.
    ``period_s`` must be a whole number of substeps.
    """

    pose_rad: tuple[float, float, float]
    params: LegParameters = TABLE3_NOMINAL
    geometry: LegGeometry = TABLE2_GEOMETRY
    force_gain: float = 0.0
    tau_a_s: float = 0.2
    air_stiffness_N_per_m: float = 10000.0
    period_s: float = 0.016
    substep_s: float = 0.001
    max_force_N: float = 1100.0
    force_noise_std_N: float = 0.5
    displacement_noise_std_m: float = 5.0e-5
    # Samples kept when nobody drains them (the oldest go first; read_samples shows the gap).
    buffer_s: float = 60.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("force_gain", "tau_a_s", "air_stiffness_N_per_m", "period_s", "substep_s", "max_force_N",
                     "force_noise_std_N", "displacement_noise_std_m", "buffer_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if self.force_gain < 0 or self.air_stiffness_N_per_m < 0 or self.force_noise_std_N < 0 or self.displacement_noise_std_m < 0:
            raise ValueError("force_gain, air stiffness and noise levels must be non-negative")
        if self.tau_a_s <= 0 or self.substep_s <= 0 or self.period_s <= 0 or self.max_force_N <= 0 or self.buffer_s <= 0:
            raise ValueError("tau_a_s, substep_s, period_s, max_force_N and buffer_s must be positive")
        n = self.period_s / self.substep_s
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ValueError(f"period_s {self.period_s} must be a whole number of {self.substep_s} s substeps")
        if len(self.pose_rad) != 3 or not all(math.isfinite(float(v)) for v in self.pose_rad):
            raise ValueError("pose_rad must be three finite angles")


class ForceLoopRig:
    """The cylinder with its inner force loop pushing on the 3-DOF leg (see the module).

    ``apply(reference_N or None)`` sets the reference for the next periods,
    ``advance(duration_s)`` runs the physics in 1 ms substeps, ``read_samples()``
    drains the 1 kHz samples, ``measure()`` reads the sensors now.

    Raises
    ------
    ValueError
        If the configuration is invalid or the leg is not stable in the pose
        (its linearisation has a pole in the right half-plane: it would fall).

    Examples
    --------
    >>> from hardware.plants.leg3dof import configuration_angles_rad
    >>> rig = ForceLoopRig(ForceLoopRigConfig(tuple(configuration_angles_rad(2)), force_gain=10.0))
    >>> rig.apply(20.0); rig.advance(0.016)
    >>> first, block = rig.read_samples()
    >>> first, block.shape
    (0, (2, 16))
    >>> rig.advance(2.0); rig.read_samples()[0]
    16
    >>> abs(rig.force_N - 20.0) < 2.0 and rig.displacement_m() > 0.005
    True
    """

    def __init__(self, config: ForceLoopRigConfig):
        self.config = c = config
        self.leg = Leg3DofSimulator(Leg3DofConfig(
            geometry=c.geometry, params=c.params, pose_rad=tuple(float(v) for v in c.pose_rad),
            displacement_noise_std_m=c.displacement_noise_std_m, force_noise_std_N=c.force_noise_std_N,
            max_step_s=c.substep_s, seed=c.seed,
        ))
        if np.max(np.linalg.eigvals(self.leg._lin.A).real) >= 0.0:
            raise ValueError("the leg is not stable in this pose (gravity outweighs the joint stiffness): no rest to start from")
        self.substeps_per_period = int(round(c.period_s / c.substep_s))
        self._decay = math.exp(-c.substep_s / c.tau_a_s)  # the lag's factor over one substep
        self._k_air_tau = c.air_stiffness_N_per_m * c.tau_a_s
        self.reference_N: float | None = None
        self.target_N = 0.0
        self.force_N = 0.0  # the true force on the sole, held over the current substep
        self._last_force_reading_N = 0.0  # the load cell's newest sample (what the firmware reads)
        self._substep = 0  # substeps run since the start
        self.capacity = max(1, int(round(c.buffer_s / c.substep_s)))
        self._buf = np.zeros((2, self.capacity))
        self._read_index = 0

    # -- plant interface -------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Device time since the set-up was built [s]."""
        return self._substep * self.config.substep_s

    @property
    def samples_rate_hz(self) -> float:
        return 1.0 / self.config.substep_s

    @property
    def samples_produced(self) -> int:
        """Samples made since the start (the index of the next one)."""
        return self._substep

    @property
    def safe_state(self) -> bool:
        return self.reference_N is None

    def apply(self, reference_N: float | None) -> None:
        """Set the force reference the firmware tracks from the next period start.

        Parameters
        ----------
        reference_N : float or None
            Vertical force on the sole [N, positive up]; ``None`` for the safe
            state (target 0: the valves vent towards no force).
        """
        if reference_N is not None:
            reference_N = float(reference_N)
            if not math.isfinite(reference_N):
                raise ValueError("reference_N must be finite")
        self.reference_N = reference_N

    def _firmware_target(self) -> float:
        r = self.reference_N
        if r is None:
            return 0.0
        target = r + self.config.force_gain * (r - self._last_force_reading_N)
        cap = self.config.max_force_N
        return min(max(target, -cap), cap)

    def advance(self, duration_s: float) -> None:
        """Run ``duration_s`` (a whole number of 1 ms substeps) of the rig and leg.

        The firmware's target is set at every period start, counted in device
        time from the set-up's start, whatever chunks the time comes in.
        """
        c = self.config
        n = int(round(duration_s / c.substep_s))
        if n <= 0:
            return
        if abs(n * c.substep_s - duration_s) > 1e-6 * c.substep_s + 1e-12:
            raise ValueError(f"advance by whole {c.substep_s} s substeps, got {duration_s!r} s")
        leg, buf, cap = self.leg, self._buf, self.capacity
        per, decay, k_air_tau, h = self.substeps_per_period, self._decay, self._k_air_tau, c.substep_s
        force, target, k = self.force_N, self.target_N, self._substep
        reading = self._last_force_reading_N
        for _ in range(n):
            if k % per == 0:
                self._last_force_reading_N = reading
                target = self.target_N = self._firmware_target()
            # Exact over the substep with v held: F -> target - k_air tau_a v with the lag tau_a.
            settle = target - k_air_tau * leg.velocity_m_per_s()
            force = settle + (force - settle) * decay
            leg.apply(force)
            displacement, reading, _v = leg.measure()  # the leg's noisy force reading is the load cell
            slot = k % cap
            buf[0, slot] = reading
            buf[1, slot] = displacement
            leg.advance(h)
            k += 1
        self.force_N, self._substep, self._last_force_reading_N = force, k, reading

    def read_samples(self) -> tuple[int, np.ndarray]:
        """Drain the samples made since the last call.

        Returns
        -------
        first_sample_index : int
            Index of the block's first sample since the set-up's start (a jump
            past the previous block's end means the buffer overflowed).
        block : ndarray, shape (2, n)
            Rows :data:`SAMPLE_CHANNELS`: load-cell force [N] and foot
            displacement [m], at :attr:`samples_rate_hz`.
        """
        end = self._substep
        first = max(self._read_index, end - self.capacity)
        self._read_index = end
        if first == end:
            return first, np.zeros((2, 0))
        idx = np.arange(first, end) % self.capacity
        return first, self._buf[:, idx]

    def displacement_m(self) -> float:
        """True foot displacement from the equilibrium (m, positive up)."""
        return self.leg.displacement_m()

    def measure(self) -> tuple[float, float, float, float]:
        """``(displacement_m, velocity_m_per_s, force_N, target_N)`` now: sensors, true velocity, the valves' target."""
        displacement, force, velocity = self.leg.measure()
        return displacement, velocity, force, self.target_N

    def force_loop_parameters(self) -> dict[str, float]:
        """What the backend needs to check the inner loop's stability.

        Returns
        -------
        dict
            ``kp`` (dimensionless), ``tau_a_s``, ``air_stiffness_N_per_m``,
            ``period_s`` (T, where the firmware sets the target) and
            ``substep_s`` (the valves' and the DAQ's 1 ms).
        """
        c = self.config
        return {"kp": float(c.force_gain), "tau_a_s": float(c.tau_a_s), "air_stiffness_N_per_m": float(c.air_stiffness_N_per_m),
                "period_s": float(c.period_s), "substep_s": float(c.substep_s)}
