"""Simulator of the servo-pneumatic leg rig of seed 002 (and 003).

Physics, integrated with a fixed step finer than the control period:

* A double-acting cylinder (Table 1 geometry).  Each chamber holds an air mass
  ``m_i``; its pressure follows the isothermal ideal gas law
  ``P_i = m_i R T / V_i(x)`` (eq. 6), so the piston force ``F_p = P1 A1 - P2 A2
  - Pa Ar`` (eq. 4) has the pressure- and position-dependent stiffness of eq. 7
  without it being programmed in: it is what a closed gas volume does.
* Two on/off valves, one per chamber, driven by PWM at the control period
  (seed 002 takes the sampling period equal to T_PWM = 16 ms).  In each PWM
  period a valve connects its chamber to supply or to exhaust for an on-time
  centred in the period and is closed for the rest.  Flow through an open valve is the ISO 6358 model
  (sonic conductance C, critical pressure ratio b).
* The valve driver (the device's firmware) turns the controller output u_c,
  which stands for k*x_e (seed 002, after eq. 10), into target air masses that
  put the stiffness equilibrium at x_e = u_c / k while holding the chamber-2
  pressure at the rig's pressure level.  It chooses each on-time so that the
  air mass closes ``1 - exp(-T/tau_a)`` of its gap per period: the paper's
  first-order valve-and-thermodynamics lag G2 = 1/(tau_a s + 1), realised by
  on/off valves, and saturating at the valve's flow capacity as a real one does.
* The leg as the second-order impedance of eq. 9 (m_f, c_f, k_f about its
  equilibrium x_ef = 0) with an optional voluntary force F_L.
* Sensors: a 12-bit potentiometer over 275 mm and 12-bit 0-10 bar pressure
  sensors (quantised, with noise), and a load cell with noise.

Safe state: the driver targets F_p = 0 at the current position (no
assistance), and closes both valves once the air masses are there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from hardware.plants.pneumatic_cylinder import CylinderGeometry
from hardware.profiles import load_rig_profile
from hardware.sim.patient import VoluntaryForce

__all__ = ["PneumaticRigConfig", "PneumaticRigSimulator"]

# ISO 6358 reference conditions for the sonic conductance.
_RHO0_KG_PER_M3 = 1.185
_T0_K = 293.15


@dataclass(frozen=True)
class PneumaticRigConfig:
    """Parameters of the simulated rig.

    The cylinder geometry is Table 1 of seed 002.  The paper leaves out the
    moving mass, friction, tau_a and the leg impedance: they have no defaults
    here and come from a calibrated rig profile (:meth:`from_profile`,
    ``hardware/profiles/seed-002.json``).  Values in neither are chosen here
    and documented by their field.
    """

    moving_mass_kg: float
    viscous_damping_N_s_per_m: float
    tau_a_s: float
    leg_mass_kg: float
    leg_damping_N_s_per_m: float
    leg_stiffness_N_per_m: float
    period_s: float = 0.016
    # Stiffness level of seed 002's "medium" level, at mid-stroke (Fig. 10/11).
    nominal_stiffness_N_per_m: float = 10000.0
    # About 6 bar gauge supply (seed 002: "at about 6 bar ... up to 1100 N").
    supply_pressure_Pa: float = 6.96e5
    # MHE3-MS1H-3/2G-1/8: nominal flow about 90 l/min, i.e. C of about 0.6 l/(s bar).
    valve_sonic_conductance_m3_per_s_Pa: float = 6.0e-9
    valve_critical_pressure_ratio: float = 0.3
    # Integration step: at most this, and an integer fraction of the period.
    max_substep_s: float = 0.0005
    position_noise_m: float = 5.0e-5
    force_noise_N: float = 0.5
    pressure_noise_Pa: float = 300.0
    seed: int = 0
    geometry: CylinderGeometry = field(default_factory=CylinderGeometry)

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{name} must be finite")
        if self.period_s <= 0 or self.max_substep_s <= 0 or self.tau_a_s <= 0:
            raise ValueError("period, substep and tau_a must be positive")

    @classmethod
    def from_profile(cls, profile: dict | str = "seed-002", **overrides) -> "PneumaticRigConfig":
        """Build from a rig profile (a dict or a shipped profile's name); ``overrides`` win."""
        if isinstance(profile, str):
            profile = load_rig_profile(profile)
        known = {k: v for k, v in profile.items() if k in cls.__dataclass_fields__ and k != "geometry"}
        return cls(**{**known, **overrides})


class PneumaticRigSimulator:
    """The rig's physics behind the device-node plant interface.

    ``measure()`` reads the sensors, ``apply(u_c_N)`` sets the driver's target
    (``None`` means safe state), ``advance(duration_s)`` integrates the physics.

    Examples
    --------
    >>> sim = PneumaticRigSimulator(PneumaticRigConfig.from_profile(seed=1))
    >>> sim.apply(None); sim.advance(0.016)
    >>> len(sim.measure())
    6
    """

    def __init__(self, config: PneumaticRigConfig, patient: VoluntaryForce | None = None):
        self.config = config
        self.patient = patient or VoluntaryForce()
        g = config.geometry
        self._g = g
        self._rt = g.gas_constant_J_per_kg_K * g.temperature_K
        self._rng = np.random.default_rng(config.seed)
        self.n_substeps = max(1, math.ceil(config.period_s / config.max_substep_s - 1e-9))
        self.substep_s = config.period_s / self.n_substeps
        self.p_level_Pa = self._pressure_level_for(config.nominal_stiffness_N_per_m)
        self.t_s = 0.0
        self.x_m = 0.0
        self.v_m_per_s = 0.0
        self.a_m_per_s2 = 0.0
        self.m1_kg, self.m2_kg = self._target_masses(0.0)
        self.u_applied_N = 0.0
        self.safe_state = True
        self._on_time_s = (0.0, 0.0)
        self._direction = (0, 0)  # +1 supply, -1 exhaust, 0 closed

    # -- gas and geometry --------------------------------------------------------
    def _volumes(self, x_m: float) -> tuple[float, float]:
        g = self._g
        half = g.stroke_m / 2.0
        return (
            g.dead_volume_1_m3 + g.area_1_m2 * (half + x_m),
            g.dead_volume_2_m3 + g.area_2_m2 * (half - x_m),
        )

    def pressures_Pa(self) -> tuple[float, float]:
        """True chamber pressures, absolute, in Pa."""
        v1, v2 = self._volumes(self.x_m)
        return self.m1_kg * self._rt / v1, self.m2_kg * self._rt / v2

    def piston_force_N(self) -> float:
        """F_p of eq. 4 from the true pressures."""
        g = self._g
        p1, p2 = self.pressures_Pa()
        return p1 * g.area_1_m2 - p2 * g.area_2_m2 - g.ambient_pressure_Pa * g.rod_area_m2

    def stiffness_N_per_m(self) -> float:
        """k of eq. 7 at the present pressures and position."""
        g = self._g
        p1, p2 = self.pressures_Pa()
        v1, v2 = self._volumes(self.x_m)
        return p1 * g.area_1_m2**2 / v1 + p2 * g.area_2_m2**2 / v2

    def _pressure_level_for(self, k_N_per_m: float) -> float:
        # Chamber-2 pressure that, with F_p = 0 at mid-stroke, gives stiffness k (eq. 7):
        # k = (P2 A2 + Pa Ar) A1 / V1 + P2 A2^2 / V2, linear in P2.
        g = self._g
        v1, v2 = self._volumes(0.0)
        return (k_N_per_m - g.ambient_pressure_Pa * g.rod_area_m2 * g.area_1_m2 / v1) / (
            g.area_2_m2 * g.area_1_m2 / v1 + g.area_2_m2**2 / v2
        )

    def _target_masses(self, x_e_m: float) -> tuple[float, float]:
        # Air masses with F_p = 0 at x_e and P2 at the pressure level.
        g = self._g
        half = g.stroke_m / 2.0 - 1e-3
        x_e_m = min(max(x_e_m, -half), half)
        p2 = self.p_level_Pa
        p1 = (p2 * g.area_2_m2 + g.ambient_pressure_Pa * g.rod_area_m2) / g.area_1_m2
        v1, v2 = self._volumes(x_e_m)
        return p1 * v1 / self._rt, p2 * v2 / self._rt

    def _valve_mass_flow(self, p_up: float, p_down: float) -> float:
        # ISO 6358: choked below the critical ratio b, elliptic above it.
        c = self.config
        ratio = p_down / p_up
        b = c.valve_critical_pressure_ratio
        phi = 1.0 if ratio <= b else math.sqrt(max(0.0, 1.0 - ((ratio - b) / (1.0 - b)) ** 2))
        temp = self._g.temperature_K
        return c.valve_sonic_conductance_m3_per_s_Pa * p_up * _RHO0_KG_PER_M3 * math.sqrt(_T0_K / temp) * phi

    def _chamber_flow(self, direction: int, p_i: float) -> float:
        c = self.config
        if direction > 0:
            return self._valve_mass_flow(c.supply_pressure_Pa, p_i) if p_i < c.supply_pressure_Pa else 0.0
        if direction < 0:
            pa = self._g.ambient_pressure_Pa
            return -self._valve_mass_flow(p_i, pa) if p_i > pa else 0.0
        return 0.0

    # -- plant interface -------------------------------------------------------
    def apply(self, u_c_N: float | None) -> None:
        """Set the valve driver's target for the next PWM period.

        Parameters
        ----------
        u_c_N : float or None
            The controller output of seed 002 eq. 31 (it stands for k*x_e), or
            ``None`` for the safe state: F_p driven to zero, then valves closed.
        """
        k = self.stiffness_N_per_m()
        if u_c_N is None:
            self.safe_state = True
            x_e = self.x_m
            self.u_applied_N = k * self.x_m
        else:
            self.safe_state = False
            x_e = u_c_N / k
            self.u_applied_N = u_c_N
        targets = self._target_masses(x_e)
        fraction = 1.0 - math.exp(-self.config.period_s / self.config.tau_a_s)
        p = self.pressures_Pa()
        on_times, directions = [], []
        for target, mass, p_i in zip(targets, (self.m1_kg, self.m2_kg), p):
            wanted_kg = (target - mass) * fraction
            if self.safe_state and abs(target - mass) < 1e-3 * target:
                on_times.append(0.0)
                directions.append(0)  # there: valves closed
                continue
            direction = 1 if wanted_kg > 0 else -1
            rate = abs(self._chamber_flow(direction, p_i))
            on_time = self.config.period_s if rate <= 0 else min(self.config.period_s, abs(wanted_kg) / rate)
            on_times.append(on_time if rate > 0 else 0.0)
            directions.append(direction)
        self._on_time_s = (on_times[0], on_times[1])
        self._direction = (directions[0], directions[1])

    def advance(self, duration_s: float) -> None:
        """Integrate the physics over one PWM period (``duration_s``)."""
        c, g = self.config, self._g
        n = max(1, round(duration_s / self.substep_s))
        dt = duration_s / n
        total_mass = c.moving_mass_kg + c.leg_mass_kg
        half = g.stroke_m / 2.0
        # Centre-aligned PWM: each valve's pulse sits in the middle of the period, so
        # the air it moves arrives, on average, half a period after the command, as
        # with the paper's continuous lag (an edge-aligned pulse arrives earlier and
        # moves boundary 2 of the stability region up by about 13 %).
        windows = [((duration_s - on) / 2.0, (duration_s + on) / 2.0) for on in self._on_time_s]
        for i in range(n):
            t0 = i * dt
            p1, p2 = self.pressures_Pa()
            # Share of this substep each valve is open (exact PWM edges within the step).
            open1 = max(0.0, min(t0 + dt, windows[0][1]) - max(t0, windows[0][0]))
            open2 = max(0.0, min(t0 + dt, windows[1][1]) - max(t0, windows[1][0]))
            self.m1_kg = max(1e-9, self.m1_kg + open1 * self._chamber_flow(self._direction[0], p1))
            self.m2_kg = max(1e-9, self.m2_kg + open2 * self._chamber_flow(self._direction[1], p2))
            f_p = self.piston_force_N()
            f_l = self.patient.force_N(self.t_s)
            # Piston + leg (eq. 1 with eq. 9): (m + m_f) a = F_p + F_L - (c + c_f) v - k_f x.
            a = (
                f_p + f_l
                - (c.viscous_damping_N_s_per_m + c.leg_damping_N_s_per_m) * self.v_m_per_s
                - c.leg_stiffness_N_per_m * self.x_m
            ) / total_mass
            self.v_m_per_s += a * dt  # semi-implicit Euler: stable for this stiff spring
            self.x_m += self.v_m_per_s * dt
            if abs(self.x_m) > half:  # end cushion: the piston stops at the stroke end
                self.x_m = math.copysign(half, self.x_m)
                self.v_m_per_s = 0.0
            self.a_m_per_s2 = a
            self.t_s += dt

    def interaction_force_N(self) -> float:
        """True load-cell force of the leg on the piston (eq. 9), positive upward."""
        c = self.config
        return (
            self.patient.force_N(self.t_s)
            - c.leg_damping_N_s_per_m * self.v_m_per_s
            - c.leg_stiffness_N_per_m * self.x_m
            - c.leg_mass_kg * self.a_m_per_s2
        )

    def measure(self) -> tuple[float, ...]:
        """Sensor readings in the order of ``PNEUMATIC_STATE``'s channels."""
        c = self.config
        rng = self._rng
        pot_lsb_m = 0.275 / 4096
        x = round((self.x_m + rng.normal(0.0, c.position_noise_m)) / pot_lsb_m) * pot_lsb_m
        p_lsb = 1.0e6 / 4096
        pa = self._g.ambient_pressure_Pa
        p1, p2 = self.pressures_Pa()
        p1 = pa + round((p1 - pa + rng.normal(0.0, c.pressure_noise_Pa)) / p_lsb) * p_lsb
        p2 = pa + round((p2 - pa + rng.normal(0.0, c.pressure_noise_Pa)) / p_lsb) * p_lsb
        force = self.interaction_force_N() + rng.normal(0.0, c.force_noise_N)
        return (x, self.v_m_per_s, force, p1, p2, self.u_applied_N)
