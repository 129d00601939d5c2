"""Simulator of the SEA-driven knee exoskeleton of seed 000 in vertical swing.

Physics (``hardware.plants.knee_exo``): the nonlinear knee equation with
Table 1 parameters, integrated by RK4 at ``max_substep_s``; the SEA force of
eq. 17 from the motor position ``x_m``. Around it:

* **Stepper + belt + ball screw** (the paper: MOONS 13 kg cm stepper,
  micro-step driver, belt and pulley, ball screw). The firmware moves the
  carriage towards the commanded ``x_m`` with a position loop limited in
  speed and acceleration, in whole micro-steps. When the spring force
  exceeds what the motor can hold through the screw (its pull-out force), the
  carriage stops moving against it and the ``stalled`` flag is set. Lead,
  ratio, micro-stepping and limits are not in the paper: chosen values are
  documented on :class:`KneeExoSimConfig`.
* **Sensors**: the linear encoder on the spring (deflection
  ``Delta L_e - x_m``), a knee joint encoder (the paper does not say how the
  knee angle is measured; the digest infers one) with a filtered-difference
  velocity, and the step count (motor position).
* **Patient** (:class:`PatientModel`): net muscle torque that swings the knee
  along ``mean + A sin(w t)`` at a chosen frequency: an internal model (the
  nonlinear inverse dynamics with the SEA force the patient feels) plus
  muscle stiffness and damping (PD on the error), saturated at the
  patient's capacity, which ``weakness`` reduces.
* **EMG** (optional, :mod:`hardware.sim.emg`): each quadriceps channel's
  activation is the knee effort ``|tau_h|`` relative to the patient's
  capacity, scaled by the muscle's share (:data:`MUSCLE_SHARES`), plus a
  resting tone; samples at 1 kHz.
* **Maximal contraction** (:class:`Contraction`, :meth:`KneeExoSimulator.start_contraction`):
  the reference contraction (MVC) a therapist asks for. The wearer stops
  swinging, rests, then pushes into extension with all of the capacity
  ``weakness`` leaves (``-capacity``, smoothly ramped in and out) for the
  hold, then rests again; the EMG follows as it does for any effort, so the
  largest share's muscle reaches activation 1 and the others their share of
  it. A real wearer contracts because the therapist asks; this is the
  simulator's stand-in for that instruction.

Interface for a device node: ``apply(x_m_command_m or None)``,
``advance(duration_s)``, ``measure() -> KneeExoMeasurement`` (a tuple of
floats), ``read_emg() -> (first_sample_index, (3, n) array)``. ``None`` is the
safe state: the firmware's zero-force mode (the carriage follows the spring
so it never deflects: no assistance, no resistance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from hardware.plants.knee_exo import (
    TABLE1,
    KneeExoParams,
    knee_acceleration,
    knee_torque_N_m,
    phi2_from_knee_angle,
    sea_length_change_m,
    sea_lever_arm_m,
    thigh_angle,
)
from hardware.sim.emg import EmgConfig, EmgGenerator

__all__ = ["KneeExoSimConfig", "PatientModel", "Contraction", "KneeExoMeasurement", "KneeExoSimulator", "MUSCLE_SHARES"]

#: Share of the knee effort per recorded muscle (RF, VM, VL); the rest is the
#: vastus intermedius, not recorded. Rectus femoris is biarticular and
#: smaller; values within published PCSA ratios (chosen). The largest share
#: reaches activation 1 at full capacity.
MUSCLE_SHARES = (0.2, 0.3, 0.35)
# Resting tone (activation at no effort).
_TONE = 0.02
# Activation samples buffered before the EMG generator runs.
_EMG_BATCH = 250


@dataclass(frozen=True)
class PatientModel:
    """The patient's net knee muscle torque for a voluntary swing.

    Parameters
    ----------
    frequency_rad_s : float
        Swing frequency (0: hold ``mean_rad``).
    amplitude_rad, mean_rad : float
        Knee-angle reference ``mean + A sin(phase)`` (flexion positive).
    weakness : float
        Fraction of the healthy capacity lost, in [0, 1).
    healthy_max_torque_N_m : float
        Healthy peak knee torque available for the swing (chosen: 30 N m).
    stiffness_N_m_per_rad, damping_N_m_s_per_rad : float
        Muscle stiffness and damping around the reference (the feedback part).
    ramp_s : float
        The swing's amplitude and mean ramp in smoothly over this time.
    active : bool
        False: a relaxed patient (no muscle torque; passive mode).
    """

    frequency_rad_s: float = 3.8
    amplitude_rad: float = 0.35
    mean_rad: float = 0.4
    weakness: float = 0.5
    healthy_max_torque_N_m: float = 30.0
    stiffness_N_m_per_rad: float = 20.0
    damping_N_m_s_per_rad: float = 0.6
    ramp_s: float = 1.0
    active: bool = True

    def __post_init__(self) -> None:
        for name in ("frequency_rad_s", "amplitude_rad", "mean_rad", "healthy_max_torque_N_m",
                     "stiffness_N_m_per_rad", "damping_N_m_s_per_rad", "ramp_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or (value < 0 and name != "mean_rad"):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (0.0 <= self.weakness < 1.0):
            raise ValueError(f"weakness must be in [0, 1), got {self.weakness!r}")

    @property
    def capacity_N_m(self) -> float:
        """Largest torque the patient can produce."""
        return (1.0 - self.weakness) * self.healthy_max_torque_N_m


@dataclass(frozen=True)
class Contraction:
    """A maximal voluntary contraction of the knee extensors: rest, push, rest.

    Parameters
    ----------
    onset_s : float
        Rest before the push starts (the exoskeleton settles at its hold angle).
    hold_s : float
        Length of the push, ramps included.
    ramp_s : float
        Smooth rise to full effort at the start of the push, and fall at its end.

    Examples
    --------
    >>> c = Contraction(onset_s=1.0, hold_s=3.0, ramp_s=0.5)
    >>> [round(c.level(t), 3) for t in (0.5, 1.25, 2.0, 3.75, 4.5)]
    [0.0, 0.5, 1.0, 0.5, 0.0]
    """

    onset_s: float = 3.0
    hold_s: float = 4.0
    ramp_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("onset_s", "hold_s", "ramp_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"contraction {name} must be finite and >= 0, got {value!r}")
        if 2 * self.ramp_s > self.hold_s:
            raise ValueError("a contraction's two ramps must fit in its hold")

    def level(self, t_s: float) -> float:
        """Effort in [0, 1] at ``t_s`` since the contraction was asked for."""
        u = t_s - self.onset_s
        if u <= 0 or u >= self.hold_s:
            return 0.0
        edge = min(u, self.hold_s - u)
        if self.ramp_s <= 0 or edge >= self.ramp_s:
            return 1.0
        s = edge / self.ramp_s
        return s * s * (3 - 2 * s)


@dataclass(frozen=True)
class KneeExoSimConfig:
    """Parameters of the simulated exoskeleton (chosen values documented per field)."""

    period_s: float = 0.001
    max_substep_s: float = 0.001
    plant: KneeExoParams = TABLE1
    # Ball screw lead and belt ratio: 10 mm per screw turn, 1:1 pulleys.
    lead_m_per_rev: float = 0.010
    pulley_ratio: float = 1.0
    # 1.8 degree stepper, 8 micro-steps: 1600 steps per turn (6.25 um per step).
    steps_per_rev: int = 1600
    # 13 kg cm holding torque (paper), 90 % screw efficiency.
    motor_torque_N_m: float = 1.27
    screw_efficiency: float = 0.9
    # Firmware position loop: gain [1/s], speed and acceleration limits.
    position_gain_per_s: float = 300.0
    max_speed_m_per_s: float = 0.25
    max_accel_m_per_s2: float = 30.0
    # Carriage travel (the SEA shortens as the knee flexes: Delta L_e < 0).
    x_m_limits_m: tuple[float, float] = (-0.20, 0.05)
    # Knee range of motion, with stiff end stops beyond it.
    knee_limits_rad: tuple[float, float] = (-0.05, 1.6)
    end_stop_N_m_per_rad: float = 300.0
    # 14-bit absolute knee encoder; linear spring encoder 1 um, with noise.
    knee_encoder_counts: int = 16384
    spring_encoder_m: float = 1.0e-6
    spring_noise_m: float = 0.5e-6
    velocity_filter_hz: float = 40.0
    emg: EmgConfig | None = field(default_factory=EmgConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.period_s > 0 and self.max_substep_s > 0):
            raise ValueError("period and substep must be positive")
        lo, hi = self.x_m_limits_m
        if not lo < 0 < hi:
            raise ValueError("x_m limits must contain 0")

    @property
    def step_m(self) -> float:
        """Carriage travel per micro-step."""
        return self.lead_m_per_rev / (self.steps_per_rev * self.pulley_ratio)

    @property
    def max_force_N(self) -> float:
        """Force the motor holds through the screw: ``2 pi eta T ratio / lead``."""
        return 2 * math.pi * self.screw_efficiency * self.motor_torque_N_m * self.pulley_ratio / self.lead_m_per_rev


class KneeExoMeasurement(NamedTuple):
    """What the device reports each period (``measure()``); SI units."""

    knee_angle_rad: float
    knee_velocity_rad_s: float
    spring_deflection_m: float
    motor_position_m: float
    x_m_command_m: float
    sea_force_N: float
    sea_torque_N_m: float
    muscle_torque_N_m: float
    motor_torque_N_m: float
    stalled: float
    safe_state: float


class KneeExoSimulator:
    """The knee exoskeleton and its wearer, behind the device-node plant interface.

    Examples
    --------
    >>> sim = KneeExoSimulator(KneeExoSimConfig(emg=None), PatientModel(frequency_rad_s=2.0))
    >>> sim.apply(None); sim.advance(0.01)
    >>> m = sim.measure()
    >>> len(m), m.safe_state
    (11, 1.0)
    """

    def __init__(self, config: KneeExoSimConfig | None = None, patient: PatientModel | None = None):
        self.config = c = config or KneeExoSimConfig()
        self.patient = patient or PatientModel()
        self._rng = np.random.default_rng(c.seed)
        self.n_substeps = max(1, math.ceil(c.period_s / c.max_substep_s - 1e-9))
        self.dt_s = c.period_s / self.n_substeps
        self.t_s = 0.0
        self.phase_rad = 0.0
        self.phi2 = phi2_from_knee_angle(0.0, c.plant)
        self.phi2_d = 0.0
        self.phi2_dd = 0.0
        self.x_m = 0.0
        self.x_m_rate = 0.0
        self.command_m: float | None = None
        self.safe_state = True
        self.stalled = False
        self.tau_h = 0.0
        self.force_N = 0.0
        self._vel_est = 0.0
        self._last_angle_meas = self._encoder(self.knee_angle_rad)
        self._emg = EmgGenerator(c.emg) if c.emg is not None else None
        self._emg_period = 1.0 / c.emg.fs_hz if c.emg is not None else math.inf
        self._emg_next_t = 0.0
        self._emg_act: list[tuple[float, float, float]] = []
        self._emg_acc: list[float] = []
        self._emg_blocks: list[np.ndarray] = []
        self._emg_first = 0
        self._contraction: Contraction | None = None
        self._contraction_t0_s = 0.0

    # -- state ------------------------------------------------------------------
    @property
    def knee_angle_rad(self) -> float:
        """True knee angle ``phi_h = phi2 - phi1``."""
        phi1, _ = thigh_angle(self.phi2, self.config.plant)
        return self.phi2 - phi1

    @property
    def knee_velocity_rad_s(self) -> float:
        _, d1 = thigh_angle(self.phi2, self.config.plant)
        return (1.0 - d1) * self.phi2_d

    def set_patient(self, patient: PatientModel) -> None:
        """Change the patient model (e.g. the swing frequency); the swing's phase carries on."""
        self.patient = patient

    def start_contraction(self, contraction: Contraction) -> None:
        """The wearer performs ``contraction`` from now on (instead of the swing), until :meth:`end_contraction`."""
        self._contraction = contraction
        self._contraction_t0_s = self.t_s

    def end_contraction(self) -> None:
        """Back to the patient model's own behaviour."""
        self._contraction = None

    @property
    def contracting(self) -> bool:
        """True while a contraction was asked for (whatever its phase)."""
        return self._contraction is not None

    # -- plant interface --------------------------------------------------------
    def apply(self, x_m_command_m: float | None) -> None:
        """Set the carriage target [m] for the next period; ``None``: safe (zero-force) mode.

        Raises
        ------
        ValueError
            If the command is not a finite number.
        """
        if x_m_command_m is None:
            self.command_m = None
            self.safe_state = True
            return
        x = float(x_m_command_m)
        if not math.isfinite(x):
            raise ValueError(f"x_m command must be finite, got {x_m_command_m!r}")
        lo, hi = self.config.x_m_limits_m
        self.command_m = min(max(x, lo), hi)
        self.safe_state = False

    def advance(self, duration_s: float) -> None:
        """Integrate ``duration_s`` of physical time (whole substeps)."""
        n = max(1, round(duration_s / self.dt_s))
        for _ in range(n):
            self._substep(self.dt_s)
        if len(self._emg_act) >= _EMG_BATCH:
            self._flush_emg()

    def measure(self) -> KneeExoMeasurement:
        """Read the sensors (quantised, noisy) and the true torques."""
        c = self.config
        p = c.plant
        phi_h = self.knee_angle_rad
        angle = self._encoder(phi_h)
        dL = sea_length_change_m(phi_h, p)
        defl = dL - self.x_m + c.spring_noise_m * float(self._rng.standard_normal())
        defl = round(defl / c.spring_encoder_m) * c.spring_encoder_m
        arm = sea_lever_arm_m(phi_h, p)
        motor_torque = self.force_N * c.lead_m_per_rev / (2 * math.pi * c.screw_efficiency * c.pulley_ratio)
        return KneeExoMeasurement(
            angle,
            self._vel_est,
            defl,
            round(self.x_m / c.step_m) * c.step_m,
            self._target(),
            self.force_N,
            -self.force_N * arm,
            self.tau_h,
            motor_torque,
            1.0 if self.stalled else 0.0,
            1.0 if self.safe_state else 0.0,
        )

    def read_emg(self) -> tuple[int, np.ndarray]:
        """EMG since the last call: ``(index of its first sample, (3, n) array in mV)``."""
        self._flush_emg()
        if not self._emg_blocks:
            return self._emg_first, np.zeros((3, 0))
        block = np.concatenate(self._emg_blocks, axis=1)
        self._emg_blocks.clear()
        first = self._emg_first
        self._emg_first += block.shape[1]
        return first, block

    # -- internals --------------------------------------------------------------
    def _flush_emg(self) -> None:
        # Raw EMG is synthesised in batches (per-sample filtering would cost more
        # than the physics); the samples are the same whatever the batch size.
        if self._emg is not None and self._emg_act:
            act = np.asarray(self._emg_act).T
            self._emg_blocks.append(self._emg.generate(act, np.asarray(self._emg_acc)))
            self._emg_act.clear()
            self._emg_acc.clear()

    def _encoder(self, angle: float) -> float:
        q = 2 * math.pi / self.config.knee_encoder_counts
        return round(angle / q) * q

    def _target(self) -> float:
        if self.command_m is not None:
            return self.command_m
        # Zero-force mode: follow the spring (Delta L_e from x_m and the deflection).
        return sea_length_change_m(self.knee_angle_rad, self.config.plant)

    def _reference(self) -> tuple[float, float, float]:
        pt = self.patient
        a, m, w, th = pt.amplitude_rad, pt.mean_rad, pt.frequency_rad_s, self.phase_rad
        s = min(self.t_s / pt.ramp_s, 1.0) if pt.ramp_s > 0 else 1.0
        # Smoothstep ramp r(t) on both mean and amplitude: r = 3s^2 - 2s^3.
        r = s * s * (3 - 2 * s)
        r_d = 6 * s * (1 - s) / pt.ramp_s if s < 1.0 else 0.0
        r_dd = (6 - 12 * s) / pt.ramp_s**2 if s < 1.0 else 0.0
        y, y_d, y_dd = m + a * math.sin(th), a * w * math.cos(th), -a * w * w * math.sin(th)
        return r * y, r_d * y + r * y_d, r_dd * y + 2 * r_d * y_d + r * y_dd

    def _muscle_torque(self, phi_h: float, phi_h_d: float) -> float:
        pt = self.patient
        if self._contraction is not None:
            # Knee extensors: extension is negative (flexion positive).
            return -pt.capacity_N_m * self._contraction.level(self.t_s - self._contraction_t0_s)
        if not pt.active:
            return 0.0
        ref, ref_d, ref_dd = self._reference()
        p = self.config.plant
        # Internal model: the torque the swing needs along the reference, with the
        # exo's push as felt now (the motor's position and rate).
        ff = knee_torque_N_m(ref, ref_d, ref_dd, self.x_m, self.x_m_rate, p)
        tau = ff + pt.stiffness_N_m_per_rad * (ref - phi_h) + pt.damping_N_m_s_per_rad * (ref_d - phi_h_d)
        cap = pt.capacity_N_m
        return min(max(tau, -cap), cap)

    def _stepper(self, dt: float, force_N: float) -> None:
        c = self.config
        target = self._target()
        lo, hi = c.x_m_limits_m
        target = min(max(target, lo), hi)
        v_des = c.position_gain_per_s * (target - self.x_m)
        v_des = min(max(v_des, -c.max_speed_m_per_s), c.max_speed_m_per_s)
        dv = min(max(v_des - self.x_m_rate, -c.max_accel_m_per_s2 * dt), c.max_accel_m_per_s2 * dt)
        v = self.x_m_rate + dv
        # Pull-out: beyond its force the motor cannot push further into the spring.
        self.stalled = abs(force_N) >= c.max_force_N and v * force_N < 0
        if self.stalled:
            v = 0.0
        self.x_m = min(max(self.x_m + v * dt, lo), hi)
        self.x_m_rate = v

    def _end_stop(self, phi_h: float, phi_h_d: float) -> float:
        lo, hi = self.config.knee_limits_rad
        k = self.config.end_stop_N_m_per_rad
        if phi_h < lo:
            return k * (lo - phi_h) - 2.0 * min(phi_h_d, 0.0)
        if phi_h > hi:
            return k * (hi - phi_h) - 2.0 * max(phi_h_d, 0.0)
        return 0.0

    def _deriv(self, phi2: float, phi2_d: float, tau_h: float) -> tuple[float, float]:
        p = self.config.plant
        thigh = thigh_angle(phi2, p)
        phi1, d1 = thigh
        stop = self._end_stop(phi2 - phi1, (1.0 - d1) * phi2_d)
        acc, force = knee_acceleration(phi2, phi2_d, tau_h + stop, self.x_m, self.x_m_rate, p, thigh)
        return acc, force

    def _substep(self, dt: float) -> None:
        phi_h, phi_h_d = self.knee_angle_rad, self.knee_velocity_rad_s
        self.tau_h = self._muscle_torque(phi_h, phi_h_d)
        _, self.force_N = self._deriv(self.phi2, self.phi2_d, self.tau_h)
        self._stepper(dt, self.force_N)
        # RK4 on (phi2, phi2_d) with the motor and muscle held over the substep.
        x, v, tau = self.phi2, self.phi2_d, self.tau_h
        a1, _ = self._deriv(x, v, tau)
        a2, _ = self._deriv(x + 0.5 * dt * v, v + 0.5 * dt * a1, tau)
        a3, _ = self._deriv(x + 0.5 * dt * (v + 0.5 * dt * a1), v + 0.5 * dt * a2, tau)
        a4, _ = self._deriv(x + dt * (v + 0.5 * dt * a2), v + dt * a3, tau)
        self.phi2 = x + dt * (v + dt * (a1 + a2 + a3) / 6.0)
        self.phi2_d = v + dt * (a1 + 2 * a2 + 2 * a3 + a4) / 6.0
        self.phi2_dd = a1
        self.t_s += dt
        self.phase_rad = (self.phase_rad + self.patient.frequency_rad_s * dt) % (2 * math.pi)
        # Firmware velocity: filtered difference of the encoder angle.
        angle = self._encoder(self.knee_angle_rad)
        raw = (angle - self._last_angle_meas) / dt
        self._last_angle_meas = angle
        k = 1.0 - math.exp(-2 * math.pi * self.config.velocity_filter_hz * dt)
        self._vel_est += k * (raw - self._vel_est)
        if self._emg is not None:
            while self._emg_next_t <= self.t_s + 1e-12:
                self._emg_act.append(self._activation())
                _, d1 = thigh_angle(self.phi2, self.config.plant)
                self._emg_acc.append((1.0 - d1) * self.phi2_dd)
                self._emg_next_t += self._emg_period

    def _activation(self) -> tuple[float, float, float]:
        pt = self.patient
        if not pt.active and self._contraction is None:
            return (_TONE, _TONE, _TONE)
        # The quadriceps co-contract through the swing: each channel follows the
        # effort |tau_h| relative to capacity, scaled by the muscle's share.
        effort = abs(self.tau_h) / pt.capacity_N_m
        top = max(MUSCLE_SHARES)
        return tuple(_TONE + share / top * effort for share in MUSCLE_SHARES)
