"""The paper's experimental check of the stability boundaries, on the simulated rig.

Seed 002 (section 5, Fig. 13) ran 20 s step-trajectory tests at the medium
stiffness level, mid-stroke, and called a run unstable from the growth of the
signal energy of ``x``, ``x_c`` and ``Delta x`` over time. Here the same test
drives :class:`hardware.sim.pneumatic_rig.PneumaticRigSimulator` with the
session's :class:`backend.session.admittance.AdmittanceController` directly,
period by period, as the session worker does (no Zenoh): the actuator
stiffness of the controller's ``k x`` term comes from the *measured*
pressures (eq. 7), ``u_c`` is clipped to the command channel's range and
``x_c`` to the stroke less the service's margin.

Energy criterion
----------------
The test starts at a **reference setting** known to be stable (by default
``K_ad = 5000 N/m`` at the tested ``C_ad``; the inner PD loop alone is not
stable with seed 002's calibration: pure position control is the
``K_ad -> inf`` end of boundary 2). Meanwhile a copy of the admittance filter
with the *tested* gains turns the measured force into the ``Delta x`` it
would command, open loop. At ``step_at_s`` the tested gains take effect (as
a live gain change: the filter keeps its memory) and ``x_d`` steps.

Each signal's energy is measured in consecutive windows (mean square
deviation from the window mean, so the step offset is not energy). Its
**growth** is the last window's energy over its floor: for ``x`` its mean
square before the step, for ``Delta x`` and ``x_c`` that of the open-loop
filter output, i.e. the force noise seen through the tested admittance
without the loop around it. The run is **unstable** when the growth of any of
``x``, ``x_c``, ``Delta x`` exceeds ``growth_threshold`` (100, i.e. 20 dB).

A stable loop ends at its closed-loop noise level, a few times the floor
(tens close to a boundary, where the noise is less damped); an unstable one
grows until the valves' flow, the ``u_c`` range or the stroke stop it, and
that limit cycle is hundreds (boundary 1: ``Delta x`` chatters by several
mm) to 1e5 times (boundary 2: the piston oscillates by centimetres) the
floor. Growth measured against the step's own transient does not work on a
noisy rig: below boundary 1 the chatter saturates within a few periods of
the gain change, so its energy no longer grows after the transient, and just
above boundary 1 the force noise keeps ``Delta x`` chattering at a level
close to the transient's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import control as ct
import numpy as np
import scipy.linalg

from backend.session.admittance import AdmittanceController, AdmittanceGains, InnerPdGains
from backend.stability.admittance_loop import RigParameters, admittance_coefficients, controller_coefficients
from hardware.plants.pneumatic_cylinder import stiffness_from_pressures
from hardware.profiles import load_rig_profile
from hardware.protocol.schemas import COMMAND_SCHEMAS
from hardware.sim.pneumatic_rig import PneumaticRigConfig, PneumaticRigSimulator

__all__ = [
    "StepTestResult",
    "window_energies",
    "run_step_test",
    "bisect_boundary",
    "ContinuousLagRigSimulator",
    "front_loaded_lag_spectral_radius",
    "STROKE_MARGIN_M",
]

#: x_c is kept this far inside the stroke ends (as the session service does).
STROKE_MARGIN_M = 0.005

SimulatorFactory = Callable[[PneumaticRigConfig], PneumaticRigSimulator]


@dataclass(frozen=True)
class StepTestResult:
    """Outcome of one simulated step test.

    Attributes
    ----------
    K_ad_N_per_m, C_ad_N_s_per_m : float
        Gains tested.
    growth : dict
        Per signal (``"x"``, ``"x_c"``, ``"delta_x"``): last-window energy
        over the reference energy (the noise floor, see the module notes).
    unstable : bool
        ``max(growth) > growth_threshold``.
    energies : dict
        Per signal, the window energies (mean squares, m^2) from the step on.
    signals : dict
        Time series: ``t_s``, ``x_m``, ``x_c_m``, ``delta_x_m``, ``k_N_per_m``,
        ``u_c_N``, ``delta_x_open_m`` (the open-loop filter before engagement).
    u_c_clipped : int
        Periods in which ``u_c`` hit the command range.
    """

    K_ad_N_per_m: float
    C_ad_N_s_per_m: float
    growth: dict[str, float]
    unstable: bool
    energies: dict[str, list[float]] = field(repr=False)
    signals: dict[str, np.ndarray] = field(repr=False)
    u_c_clipped: int = 0

    @property
    def max_growth(self) -> float:
        """Largest growth over the three signals."""
        return max(self.growth.values())


def window_energies(signal: np.ndarray, samples_per_window: int) -> np.ndarray:
    """Oscillation energy (sum of squared deviations from the window mean) per window.

    Examples
    --------
    >>> window_energies(np.array([1.0, -1.0, 1.0, -1.0, 5.0, 5.0]), 2).tolist()
    [2.0, 2.0, 0.0]
    """
    n = len(signal) // samples_per_window
    w = np.asarray(signal[: n * samples_per_window], float).reshape(n, samples_per_window)
    return ((w - w.mean(axis=1, keepdims=True)) ** 2).sum(axis=1)


def run_step_test(
    *,
    K_ad_N_per_m: float,
    C_ad_N_s_per_m: float,
    M_ad_kg: float = 0.0,
    profile: Mapping[str, Any] | str = "seed-002",
    duration_s: float = 20.0,
    step_m: float = 0.02,
    step_at_s: float = 1.0,
    window_s: float = 2.0,
    growth_threshold: float | None = None,
    criterion: str = "floor",
    reference_K_ad_N_per_m: float = 5000.0,
    seed: int = 0,
    config_overrides: Mapping[str, Any] | None = None,
    simulator_factory: SimulatorFactory | None = None,
) -> StepTestResult:
    """Run one step test of the admittance loop on the simulated rig.

    Parameters
    ----------
    K_ad_N_per_m, C_ad_N_s_per_m, M_ad_kg : float
        Admittance gains.
    profile : mapping or str, optional
        Rig profile (its calibrated parameters and inner PD gains).
    duration_s : float, optional
        Test length (the paper: 20 s).
    step_m : float, optional
        Step of ``x_d`` from mid-stroke (the paper does not give it).
    step_at_s : float, optional
        Time of the step and of the change from the reference to the tested
        gains (the noise floor is measured before it).
    window_s : float, optional
        Energy window length.
    growth_threshold : float, optional
        Growth above which the run is unstable; default 100 for
        ``criterion="floor"`` and 0.5 for ``"decay"``.
    criterion : {"floor", "decay"}, optional
        ``"floor"`` (default): growth over the noise floor (module notes).
        ``"decay"``: growth over the energy of the first window after the
        step, for noise-free variants of the simulator, which have no floor:
        the step response of a stable loop decays (below half its energy),
        that of an unstable one does not.
    reference_K_ad_N_per_m : float, optional
        ``K_ad`` of the stable reference setting before the step (its
        ``C_ad`` and ``M_ad`` are the tested ones).
    seed : int, optional
        Sensor-noise seed of the simulator.
    config_overrides : mapping, optional
        Passed to ``PneumaticRigConfig.from_profile``.
    simulator_factory : callable, optional
        Builds the simulator from the config (for variants that isolate one
        physical effect); default :class:`PneumaticRigSimulator`.

    Returns
    -------
    StepTestResult
    """
    if isinstance(profile, str):
        profile = load_rig_profile(profile)
    config = PneumaticRigConfig.from_profile(dict(profile), **{"seed": seed, **dict(config_overrides or {})})
    gains = AdmittanceGains(K_ad_N_per_m, C_ad_N_s_per_m, M_ad_kg)
    period = config.period_s
    n = int(round(duration_s / period))
    n_step = int(round(step_at_s / period))
    if not 2 <= n_step < n:
        raise ValueError("step_at_s must leave at least two periods before it and some after it")
    reference = AdmittanceGains(reference_K_ad_N_per_m, C_ad_N_s_per_m, M_ad_kg)
    out, clipped = _simulate(profile, config, reference, gains, n, n_step, step_m, simulator_factory)
    per_window = max(1, int(round(window_s / period)))
    energies: dict[str, list[float]] = {}
    growth: dict[str, float] = {}
    if criterion not in ("floor", "decay"):
        raise ValueError(f"unknown criterion {criterion!r}")
    if growth_threshold is None:
        growth_threshold = 100.0 if criterion == "floor" else 0.5
    for name, col in (("x", 1), ("x_c", 2), ("delta_x", 3)):
        e = window_energies(out[n_step:, col], per_window) / per_window
        if criterion == "floor":
            # Before the step x_d = 0, so the open-loop x_c is the open-loop delta_x.
            reference = float(np.var(out[:n_step, 6 if name != "x" else 1]))
        else:
            reference = float(e[0])
        energies[name] = e.tolist()
        growth[name] = float(e[-1] / reference) if reference > 0 else math.inf
    signals = {
        name: out[:, j].copy()
        for j, name in enumerate(("t_s", "x_m", "x_c_m", "delta_x_m", "k_N_per_m", "u_c_N", "delta_x_open_m"))
    }
    return StepTestResult(
        K_ad_N_per_m=float(K_ad_N_per_m),
        C_ad_N_s_per_m=float(C_ad_N_s_per_m),
        growth=growth,
        unstable=bool(max(growth.values()) > growth_threshold),
        energies=energies,
        signals=signals,
        u_c_clipped=clipped,
    )


def _simulate(
    profile: Mapping[str, Any],
    config: PneumaticRigConfig,
    reference: AdmittanceGains,
    gains: AdmittanceGains,
    n: int,
    n_step: int,
    step_m: float,
    simulator_factory: SimulatorFactory | None,
) -> tuple[np.ndarray, int]:
    """Close the loop for ``n`` periods; rows ``(t, x, x_c, delta_x, k, u_c, delta_x_open)``."""
    sim = (simulator_factory or PneumaticRigSimulator)(config)
    period = config.period_s
    half = config.geometry.stroke_m / 2.0
    pd = InnerPdGains(float(profile["Kp_N_per_m"]), float(profile["Kd_N_s_per_m"]))
    limits = (-half + STROKE_MARGIN_M, half - STROKE_MARGIN_M)
    ctrl = AdmittanceController(reference, pd, period, x_c_limits_m=limits)
    # Open-loop copy with the tested gains: what delta_x would be, loop aside.
    shadow = AdmittanceController(gains, pd, period, x_c_limits_m=limits)
    u_spec = COMMAND_SCHEMAS["pneumatic"].channels[0]
    out = np.zeros((n, 7))
    clipped = 0
    for i in range(n):
        x, _v, force, p1, p2, _u = sim.measure()
        # As the session worker: eq. 7 from the measured pressures, inside the stroke.
        k = float(stiffness_from_pressures(p1, p2, min(max(x, -half), half), config.geometry))
        if i < n_step:
            out[i, 6] = shadow.step(x_d_m=0.0, x_m=x, force_N=force, stiffness_N_per_m=k).delta_x_m
        elif i == n_step:
            ctrl.set_gains(gains)  # a live gain change: the filter memory is kept
        o = ctrl.step(x_d_m=step_m if i >= n_step else 0.0, x_m=x, force_N=force, stiffness_N_per_m=k)
        u_c = o.u_c_N
        if not math.isfinite(u_c):
            raise FloatingPointError("controller output not finite")
        if u_c < u_spec.minimum or u_c > u_spec.maximum:
            clipped += 1
            u_c = min(max(u_c, u_spec.minimum), u_spec.maximum)
        sim.apply(u_c)
        sim.advance(period)
        out[i, :6] = (i * period, x, o.x_c_m, o.delta_x_m, k, u_c)
    return out, clipped


def bisect_boundary(
    unstable_at: Callable[[float], bool], lo_N_per_m: float, hi_N_per_m: float, *, rel_tol: float = 0.02
) -> tuple[float, float]:
    """Bracket the ``K_ad`` where a step test changes verdict, by geometric bisection.

    Parameters
    ----------
    unstable_at : callable
        ``K_ad -> bool`` (e.g. a step test's ``unstable``).
    lo_N_per_m, hi_N_per_m : float
        Initial bracket; the verdicts at its ends must differ.
    rel_tol : float, optional
        Stop when ``hi / lo - 1 < rel_tol``.

    Returns
    -------
    lo, hi : float
        Final bracket; ``sqrt(lo * hi)`` is the boundary estimate.

    Raises
    ------
    ValueError
        If the verdicts at the ends agree.
    """
    lo, hi = float(lo_N_per_m), float(hi_N_per_m)
    v_lo = unstable_at(lo)
    if unstable_at(hi) == v_lo:
        raise ValueError(f"no change of verdict between {lo} and {hi} N/m")
    while hi / lo - 1.0 > rel_tol:
        mid = math.sqrt(lo * hi)
        if unstable_at(mid) == v_lo:
            lo = mid
        else:
            hi = mid
    return lo, hi


class ContinuousLagRigSimulator(PneumaticRigSimulator):
    """Investigation variant: the air masses follow the valve driver's targets
    with the paper's continuous first-order lag, without flow limits.

    The shipped simulator realises the lag ``G2 = 1/(tau_a s + 1)`` with on/off
    valves: each PWM period it opens a valve for just long enough to close
    ``1 - exp(-T/tau_a)`` of the air-mass gap, so the period's change arrives
    early in the period. The paper's model (and ``admittance_loop``) applies
    the lag continuously to the held ``u_c``. This variant does the latter,
    to isolate that difference (see ``tests/stability/test_simulated_boundaries.py``).
    It relies on the simulator's internals (target masses, geometry, substep)
    and is not a model of any rig.
    """

    def apply(self, u_c_N: float | None) -> None:
        k = self.stiffness_N_per_m()
        self.safe_state = u_c_N is None
        x_e = self.x_m if u_c_N is None else u_c_N / k
        self.u_applied_N = k * self.x_m if u_c_N is None else u_c_N
        self._lag_targets = self._target_masses(x_e)
        self._on_time_s, self._direction = (0.0, 0.0), (0, 0)

    def advance(self, duration_s: float) -> None:
        c, g = self.config, self._g
        n = max(1, round(duration_s / self.substep_s))
        dt = duration_s / n
        decay = math.exp(-dt / c.tau_a_s)
        total_mass = c.moving_mass_kg + c.leg_mass_kg
        half = g.stroke_m / 2.0
        t1, t2 = getattr(self, "_lag_targets", (self.m1_kg, self.m2_kg))
        for _ in range(n):
            self.m1_kg = t1 + (self.m1_kg - t1) * decay
            self.m2_kg = t2 + (self.m2_kg - t2) * decay
            a = (
                self.piston_force_N() + self.patient.force_N(self.t_s)
                - (c.viscous_damping_N_s_per_m + c.leg_damping_N_s_per_m) * self.v_m_per_s
                - c.leg_stiffness_N_per_m * self.x_m
            ) / total_mass
            self.v_m_per_s += a * dt
            self.x_m += self.v_m_per_s * dt
            if abs(self.x_m) > half:
                self.x_m = math.copysign(half, self.x_m)
                self.v_m_per_s = 0.0
            self.a_m_per_s2 = a
            self.t_s += dt


def front_loaded_lag_spectral_radius(params: RigParameters, K_ad_N_per_m: float, C_ad_N_s_per_m: float) -> float:
    """Spectral radius of the loop when the lag acts per period, at the period start.

    The linear model of the simulator's valve timing in the limit of short
    on-times: the actuator force ``w = k x_e`` follows
    ``w(n) = a w(n-1) + (1 - a) u_c(n)``, ``a = exp(-T/tau_a)``, and is held
    over period ``n`` (instead of the paper's continuous lag behind a held
    ``u_c``); the force sensor at sample ``n`` sees the acceleration of the end
    of period ``n - 1``. The same PD and admittance close the loop (eq. 31).

    Parameters
    ----------
    params : RigParameters
    K_ad_N_per_m, C_ad_N_s_per_m : float

    Returns
    -------
    float
    """
    T = params.period_s
    M, C, K = params.total_mass_kg, params.total_damping_N_s_per_m, params.total_stiffness_N_per_m
    mf, cf, kf = params.leg_mass_kg, params.leg_damping_N_s_per_m, params.leg_stiffness_N_per_m
    # Mechanics (x, v) driven by the held force w; F = -(kf x + cf v + mf a), a = (w - C v - K x)/M.
    aug = np.zeros((3, 3))
    aug[:2, :2] = [[0.0, 1.0], [-K / M, -C / M]]
    aug[1, 2] = 1.0 / M
    phi = scipy.linalg.expm(aug * T)
    Ad, Bd = phi[:2, :2], phi[:2, 2:]
    a = math.exp(-T / params.tau_a_s)
    # State (x, v, w(n-1)).
    As = np.block([[Ad, a * Bd], [np.zeros((1, 2)), np.array([[a]])]])
    Bs = np.vstack([(1 - a) * Bd, [[1 - a]]])
    Cs = np.array([[1.0, 0.0, 0.0], [-kf + mf * K / M, -cf + mf * C / M, -mf / M]])
    plant = ct.ss(As, Bs, Cs, np.zeros((2, 1)), T)
    bc1, bc2 = controller_coefficients(params)
    g1 = ct.tf([bc1, bc2], [1.0, 0.0], T)
    a0, a1, a2 = (float(v) for v in admittance_coefficients(K_ad_N_per_m, C_ad_N_s_per_m, params.M_ad_kg, T))
    g_ad = ct.tf([1.0, 0.0, 0.0], [a0, a1, a2], T)
    # u_c = k x + G1 (G_ad F - x)   (eq. 31 with x_d = 0)
    error = ct.ss([], [], [], [[1.0, 1.0]], T) * ct.append(ct.ss([], [], [], [[-1.0]], T), ct.tf2ss(g_ad))
    controller = ct.tf2ss(g1) * error + ct.ss([], [], [], [[params.actuator_stiffness_N_per_m, 0.0]], T)
    loop = ct.feedback(plant, controller, sign=+1)
    return float(np.max(np.abs(ct.poles(loop))))
