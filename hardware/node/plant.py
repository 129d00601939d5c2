"""The hardware interface a device node drives: a simulator or a real driver.

Kept apart from the node runtime (as ros2_control keeps hardware interfaces
apart from controllers) so a real driver replaces a simulator without touching
the protocol, the watchdog or the e-stop logic.
"""

from __future__ import annotations

import math
import threading
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE2_GEOMETRY, TABLE3_NOMINAL, LegGeometry, LegParameters
from hardware.protocol.frames import CommandFlags
from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS, FrameSchema
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator
from hardware.sim.emg import CHANNELS as EMG_CHANNELS
from hardware.sim.force_loop_rig import SAMPLE_CHANNELS, SAMPLE_UNITS, ForceLoopRig, ForceLoopRigConfig, parse_configuration
from hardware.sim.knee_exo import Contraction, KneeExoSimConfig, KneeExoSimulator, PatientModel
from hardware.sim.patient import VoluntaryForce
from hardware.sim.pneumatic_rig import PneumaticRigConfig, PneumaticRigSimulator

__all__ = ["Plant", "SimulatedPneumaticRig", "SimulatedKneeExo", "SimulatedCableRobot", "parse_knee_patient",
           "parse_leg_parameters", "make_plant"]

#: Control period of the cable robot: T of the paper's Table 4.
CABLE_PERIOD_S = 0.01
#: A relax hint the next session has not used by then is dropped (device time, s).
RELAX_HINT_TTL_S = 30.0
#: The effort patient eases into a session's motion over this time [s] (one cycle of eq. 43).
#: Eqs. 46-49 start at the reference torque that holds a leg at rest at full extension; a
#: session in a clinic's rotation starts with the leg still moving from the last one, and
#: that step of torque (about 5 N m at the knee in one period) threw the knee into
#: hyperextension within 0.12 s, past the session's range check. A choice: people ease in.
CABLE_EFFORT_EASE_IN_S = 2.0
#: Safe state longer than this between commands is a new session, not a watchdog blip (device time, s):
#: the knee's contraction hint ends there, whatever is left of it.
CONTRACTION_SESSION_GAP_S = 1.0

#: Control period of the simulated knee exoskeleton. The paper does not give the
#: controller's rate (an Arduino Mega drives the stepper). 10 ms (100 Hz) samples
#: the fastest designed swing (10 rad/s, 1.6 Hz) sixty times a cycle; the
#: watchdog is a time of its own (hardware.node.watchdog). The physics still
#: integrates at 1 ms and the EMG runs at 1 kHz.
KNEE_EXO_PERIOD_S = 0.010


class Plant(Protocol):
    """What a device node needs from its hardware (simulated or real)."""

    kind: str
    state_schema: FrameSchema
    command_schema: FrameSchema

    def info(self) -> dict: ...

    def read(self) -> tuple[float, ...]: ...

    def write(self, command: tuple[float, ...] | None, flags: int = 0) -> None:
        """Apply a command's values, or ``None`` for the safe state.

        ``flags`` are the command frame's :class:`CommandFlags` (e.g. ``FORCE``:
        the values are a force reference); a plant without modes ignores them.
        """

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` of physical time pass (a no-op for real hardware)."""

    # Optional: ``configure(request: dict) -> dict``, served on the node's ``config``
    # queryable (a hint to a simulator, e.g. the cable robot's relaxed patient, or a
    # set-up change such as the pneumatic rig's identification set-up).
    # Optional: ``read_emg() -> (first_index, block)`` and ``emg_rate_hz`` (published on ``emg``),
    # ``read_samples() -> (first_index, block)`` and ``samples_rate_hz`` (DAQ blocks, on ``samples``).


#: The cylinder's force capacity at about 6 bar supply (seed 002: "up to 1100 N").
PNEUMATIC_MAX_FORCE_N = 1100.0
#: Chamber pressures reported in the identification set-up [Pa, absolute]: the
#: force-loop model (:mod:`hardware.sim.force_loop_rig`) does not model them, so
#: the state frame carries plausible constants (2 bar absolute in both chambers).
IDENTIFICATION_PRESSURES_PA = (2.0e5, 2.0e5)
#: The DAQ rate of the identification set-up [Hz].
SAMPLES_RATE_HZ = 1000.0
#: The largest inner force-loop gain a set-up takes (the backend checks stability).
MAX_FORCE_GAIN = 50.0


@dataclass(frozen=True)
class _Identification:
    """The identification set-up in use: its rig, what it answers, where its sample indices start."""

    rig: ForceLoopRig
    setup: dict
    index_base: int


class SimulatedPneumaticRig:
    """The servo-pneumatic rig of seed 002 as a :class:`Plant`, with seed 003's identification set-up.

    Two set-ups, chosen with :meth:`configure` (the node's ``config`` queryable):

    ``admittance`` (the start)
        Seed 002: the cylinder under the 1-DOF leg impedance, a command's
        ``u_c_N`` is the admittance controller's output (it stands for k*x_e).
    ``identification``
        Seed 003: the cylinder vertical under the sole of the nonlinear 3-DOF
        leg (the simulated patient's true ``leg``, Table 2 geometry) in one of
        Table 1's configurations, in force control
        (:class:`~hardware.sim.force_loop_rig.ForceLoopRig`): a command with
        :attr:`CommandFlags.FORCE` carries the force reference in ``u_c_N``
        (``x_c_m`` is ignored). The DAQ samples the load cell and the foot
        displacement at 1 kHz (:meth:`read_samples`).

    A command in the wrong mode (no ``FORCE`` in the identification set-up, or
    ``FORCE`` in the admittance one) is taken as the safe state and counted in
    :attr:`wrong_mode_commands`: a controller that believes the rig is in
    another set-up must not move it.

    The state frame in the identification set-up: ``x_m`` = foot displacement
    (m, up, measured), ``v_m_per_s`` = foot velocity, ``force_N`` = load cell,
    ``p1_Pa``/``p2_Pa`` = :data:`IDENTIFICATION_PRESSURES_PA` (not modelled),
    ``u_applied_N`` = the valves' force target; each clipped to its schema
    range, as a sensor saturates at its span.
    """

    kind = "pneumatic"
    state_schema = STATE_SCHEMAS["pneumatic"]
    command_schema = COMMAND_SCHEMAS["pneumatic"]
    samples_rate_hz = SAMPLES_RATE_HZ

    def __init__(self, config: PneumaticRigConfig, patient: VoluntaryForce | None = None, leg: LegParameters = TABLE3_NOMINAL):
        self.sim = PneumaticRigSimulator(config, patient)
        self.config = config
        self.patient = patient
        self.leg = leg
        self.wrong_mode_commands = 0
        self._ident: _Identification | None = None  # replaced in one assignment (Zenoh's thread vs the loop's)
        self._next_index = 0  # the sample index the next identification set-up starts at
        self._setups = 0  # identification set-ups made so far: each draws sensor noise of its own
        self._commanded = False  # the last write was a command (a session drives the rig)
        self._lock = threading.Lock()  # a set-up change against a write
        # Clip ranges of the state channels (sensor spans), in schema order.
        self._ranges = tuple((c.minimum, c.maximum) for c in self.state_schema.channels)

    def info(self) -> dict:
        c = self.config
        params = {k: v for k, v in asdict(c).items() if k != "geometry"}
        params["geometry"] = asdict(c.geometry)
        half = c.geometry.stroke_m / 2.0
        ident = self._ident
        return {
            "kind": self.kind,
            "firmware": "sim-pneumatic-1",
            "simulated": True,
            "period_s": c.period_s,
            "parameters": params,
            "patient_model": asdict(self.sim.patient),
            "hard_limits": {
                "x_m": [-half, half],
                "force_N": [-PNEUMATIC_MAX_FORCE_N, PNEUMATIC_MAX_FORCE_N],
                "u_c_N": [-20000.0, 20000.0],
            },
            "setup": {"name": "admittance"} if ident is None else dict(ident.setup),
            "config": {"setup": ["admittance", "identification"], "leg_geometry": ["simulated patient"]},
            "samples": {"channels": list(SAMPLE_CHANNELS), "units": list(SAMPLE_UNITS), "sample_rate_hz": self.samples_rate_hz},
            # The simulated patient's true 3-DOF leg (a real rig cannot know it): for checking a fit.
            "leg_model": self.leg.as_dict(),
            "leg_model_source": "simulated truth",
            # The simulated leg's segments: Table 2's until a set-up's leg_geometry hint says otherwise.
            "leg_geometry": asdict(TABLE2_GEOMETRY if ident is None else ident.rig.config.geometry),
        }

    def configure(self, request: dict) -> dict:
        """Change the set-up (see the class); returns the set-up applied.

        Parameters
        ----------
        request : dict
            ``{"setup": "identification", "configuration": "1"|"2"|"3"|"4"|"custom:th1,th2,th3",
            "force_gain": kp}`` (kp finite, 0 <= kp <= 50) builds the force-loop
            rig in that pose, the leg at rest at its equilibrium;
            ``{"setup": "admittance"}`` goes back to seed 002's set-up.

        Returns
        -------
        dict
            ``{"setup": "identification", "configuration": label, "angles_deg": [3],
            "force_loop": ForceLoopRig.force_loop_parameters()}`` or ``{"setup": "admittance"}``.

        Raises
        ------
        ValueError
            Any other request, a bad configuration or gain, or a change while a
            session drives the rig (the last write was a command).
        """
        if not isinstance(request, dict) or request.get("setup") not in ("admittance", "identification"):
            raise ValueError(f"the pneumatic rig's config takes {{'setup': 'admittance'}} or {{'setup': 'identification', "
                             f"'configuration': ..., 'force_gain': kp}}, got {request!r}")
        self._refuse_while_commanded()
        if request["setup"] == "admittance":
            if set(request) != {"setup"}:
                raise ValueError(f"the admittance set-up takes no other keys, got {sorted(set(request) - {'setup'})}")
            with self._lock:
                self._refuse_while_commanded()
                if self._ident is not None:
                    self._leave_identification()
                    self.sim = PneumaticRigSimulator(self.config, self.patient)  # re-mounted: at rest
            return {"setup": "admittance"}
        extra = set(request) - {"setup", "configuration", "force_gain", "leg_geometry"}
        if extra or "configuration" not in request or "force_gain" not in request:
            raise ValueError(f"the identification set-up takes 'configuration', 'force_gain' and optionally "
                             f"'leg_geometry', got {sorted(request)}")
        geometry = TABLE2_GEOMETRY
        if "leg_geometry" in request:
            # A simulator's hint (as the cable robot's relax hint): the simulated patient gets the
            # treated patient's segments, so the fit's known part is the truth's. A real rig has the
            # patient's own leg and declares no such key.
            try:
                geometry = LegGeometry(**{k: float(v) for k, v in dict(request["leg_geometry"]).items()})
            except (TypeError, ValueError) as exc:
                raise ValueError(f"leg_geometry: {exc}") from None
        label, angles_deg = parse_configuration(request["configuration"])
        kp = request["force_gain"]
        if isinstance(kp, bool) or not isinstance(kp, (int, float)) or not math.isfinite(kp) or not 0.0 <= kp <= MAX_FORCE_GAIN:
            raise ValueError(f"force_gain must be a finite number within [0, {MAX_FORCE_GAIN:g}], got {kp!r}")
        c = self.config
        # One noise stream per set-up, from the node's seed and the set-up's number: with the
        # node's seed alone every record of a run carried the same sensor noise (shifted by its
        # start), which the pooled fit takes as independent.
        self._setups += 1
        noise_seed = int(np.random.SeedSequence([c.seed, self._setups]).generate_state(1)[0])
        rig = ForceLoopRig(ForceLoopRigConfig(
            pose_rad=tuple(math.radians(a) for a in angles_deg), params=self.leg, geometry=geometry,
            force_gain=float(kp), tau_a_s=c.tau_a_s, air_stiffness_N_per_m=c.nominal_stiffness_N_per_m,
            period_s=c.period_s, substep_s=1.0 / SAMPLES_RATE_HZ, max_force_N=PNEUMATIC_MAX_FORCE_N,
            force_noise_std_N=c.force_noise_N, displacement_noise_std_m=c.position_noise_m, seed=noise_seed,
        ))
        setup = {"setup": "identification", "configuration": label, "angles_deg": list(angles_deg),
                 "force_loop": rig.force_loop_parameters(), "leg_geometry": asdict(geometry)}
        with self._lock:
            self._refuse_while_commanded()
            if self._ident is not None:
                self._leave_identification()
            info_setup = {"name": "identification", "configuration": label, "angles_deg": list(angles_deg),
                          "force_loop": rig.force_loop_parameters()}
            self._ident = _Identification(rig, info_setup, self._next_index)
        return setup

    def _refuse_while_commanded(self) -> None:
        if self._commanded:
            raise ValueError("a session is driving the rig: release it (safe state) before changing the set-up")

    def _leave_identification(self) -> None:
        # Sample indices go on from where the set-up left them (monotonic for the plant's life).
        ident, self._ident = self._ident, None
        self._next_index = ident.index_base + ident.rig.samples_produced

    def read(self) -> tuple[float, ...]:
        ident = self._ident
        if ident is None:
            return self.sim.measure()
        d, v, force, target = ident.rig.measure()
        values = (d, v, force, *IDENTIFICATION_PRESSURES_PA, target)
        return tuple(min(max(x, lo), hi) for x, (lo, hi) in zip(values, self._ranges))

    def write(self, command: tuple[float, ...] | None, flags: int = 0) -> None:
        with self._lock:
            self._commanded = command is not None
            ident = self._ident
            if command is not None and bool(flags & CommandFlags.FORCE) != (ident is not None):
                self.wrong_mode_commands += 1
                command = None
            value = None if command is None else command[0]
            if ident is None:
                self.sim.apply(value)
            else:
                ident.rig.apply(value)

    def advance(self, duration_s: float) -> None:
        ident = self._ident
        if ident is None:
            self.sim.advance(duration_s)
        else:
            ident.rig.advance(duration_s)

    def read_samples(self) -> tuple[int, np.ndarray]:
        """The DAQ samples since the last call (identification set-up; empty otherwise).

        Returns
        -------
        first_sample_index : int
            Index of the block's first sample, counted over the plant's life
            (a set-up change leaves a jump over the samples nobody read).
        block : ndarray, shape (2, n)
            Load-cell force [N] and foot displacement [m] at :attr:`samples_rate_hz`;
            ``(2, 0)`` in the admittance set-up.
        """
        ident = self._ident
        if ident is None:
            return self._next_index, np.zeros((2, 0))
        first, block = ident.rig.read_samples()
        return ident.index_base + first, block


class SimulatedKneeExo:
    """The SEA knee exoskeleton of seed 000 and its wearer as a :class:`Plant`,
    with 3-channel EMG (``read_emg``, volts).

    :meth:`configure` takes the backend's ``{"patient": "contract", "onset_s":
    s, "hold_s": s}`` (the node's ``config`` queryable) before an EMG reference
    trial: through the next session the simulated wearer performs that
    maximal contraction (:class:`hardware.sim.knee_exo.Contraction`), timed
    from the session's first command, instead of swinging. A real wearer
    contracts because the therapist asks (a real device declares no
    ``config``). The hint is spent by that session and expires unused after
    :data:`RELAX_HINT_TTL_S` of device time, as the cable robot's does.
    """

    kind = "knee_exo"
    state_schema = STATE_SCHEMAS["knee_exo"]
    command_schema = COMMAND_SCHEMAS["knee_exo"]

    def __init__(self, config: KneeExoSimConfig, patient: PatientModel):
        self.sim = KneeExoSimulator(config, patient)
        self.config = config
        self.emg_rate_hz = config.emg.fs_hz if config.emg is not None else 0.0
        self._commanded = False
        self._safe_since_s = 0.0
        self._pending: tuple[Contraction, float] | None = None  # the hint and the device time it expires

    def info(self) -> dict:
        c = self.config
        return {
            "kind": self.kind,
            "firmware": "sim-knee-exo-1",
            "simulated": True,
            "period_s": c.period_s,
            "parameters": {"plant": asdict(c.plant), "x_m_limits_m": list(c.x_m_limits_m), "max_force_N": c.max_force_N},
            "patient_model": asdict(self.sim.patient),
            "emg": {"channels": list(EMG_CHANNELS), "sample_rate_hz": self.emg_rate_hz, "unit": "V"},
            "hard_limits": {
                "knee_angle_rad": list(c.knee_limits_rad),
                "x_m_m": list(c.x_m_limits_m),
                "sea_force_N": [-c.max_force_N, c.max_force_N],
            },
            "config": {"patient": ["contract"]},
        }

    def configure(self, request: dict) -> dict:
        """Take the hint of a maximal contraction for the next session (see the class).

        Raises
        ------
        ValueError
            Anything but ``{"patient": "contract"}`` with optional ``onset_s``,
            ``hold_s`` and ``ramp_s`` (finite, >= 0).
        """
        if not isinstance(request, dict) or request.get("patient") != "contract" or not set(request) <= {
                "patient", "onset_s", "hold_s", "ramp_s"}:
            raise ValueError(f"the knee exoskeleton's config takes {{'patient': 'contract', 'onset_s', 'hold_s'}}, got {request!r}")
        timing = {k: v for k, v in request.items() if k != "patient"}
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in timing.values()):
            raise ValueError(f"contraction times must be numbers, got {timing!r}")
        contraction = Contraction(**{k: float(v) for k, v in timing.items()})
        self._pending = (contraction, self.sim.t_s + RELAX_HINT_TTL_S)  # one assignment: safe from Zenoh's thread
        return {"patient": "contract", "onset_s": contraction.onset_s, "hold_s": contraction.hold_s,
                "ramp_s": contraction.ramp_s, "applies_to": "next session", "expires_in_s": RELAX_HINT_TTL_S}

    def read(self) -> tuple[float, ...]:
        return tuple(self.sim.measure())

    def write(self, command: tuple[float, ...] | None, flags: int = 0) -> None:
        commanded = command is not None
        if commanded != self._commanded:
            self._commanded = commanded
            if commanded:
                # A new session (safe for longer than a watchdog blip) ends a contraction left over.
                if self.sim.t_s - self._safe_since_s > CONTRACTION_SESSION_GAP_S:
                    self.sim.end_contraction()
                pending, self._pending = self._pending, None
                if pending is not None and self.sim.t_s <= pending[1]:
                    self.sim.start_contraction(pending[0])
            else:
                self._safe_since_s = self.sim.t_s
        self.sim.apply(None if command is None else command[0])

    def advance(self, duration_s: float) -> None:
        self.sim.advance(duration_s)

    def read_emg(self) -> tuple[int, np.ndarray]:
        first, block_mV = self.sim.read_emg()
        return first, block_mV * 1e-3


class SimulatedCableRobot:
    """The 4-cable leg robot of seed 001 and its patient as a :class:`Plant`.

    ``patient="effort"`` (default) works along eq. 43 as eqs. 46-49 describe while
    the robot is commanded, from the first command of a session on, and relaxes
    when the robot falls to its safe state (nobody trains against a limp robot);
    ``"relaxed"`` never produces torque (calibration, passive mode).

    :meth:`configure` takes the backend's ``{"patient": "relax"}`` (the node's
    ``config`` queryable): the simulated patient stays relaxed through the next
    session, as a real patient does when the therapist asks before a calibration
    (a real device has no such input; its node declares no ``config``). The hint
    is spent by that session (effort resumes with the one after) and expires
    unused after :data:`RELAX_HINT_TTL_S` of device time.
    """

    kind = "cable"
    state_schema = STATE_SCHEMAS["cable"]
    command_schema = COMMAND_SCHEMAS["cable"]

    def __init__(self, config: CableRobotConfig, patient: str = "effort"):
        if patient not in ("effort", "relaxed"):
            raise ValueError(f"bad cable-robot patient {patient!r}: use effort or relaxed")
        self.sim = CableRobotSimulator(config)
        self.patient = patient
        self._effort = False  # commanded: a session is driving the robot
        self._relax_until_s: float | None = None  # a pending relax hint, valid until this device time
        self._relaxed_session = False

    def info(self) -> dict:
        return {**self.sim.info(), "firmware": "sim-cable-1", "patient_model": self.patient, "config": {"patient": ["relax"]}}

    def configure(self, request: dict) -> dict:
        """Take a hint for the simulated patient (see the class); returns what was applied.

        Raises
        ------
        ValueError
            Anything but ``{"patient": "relax"}``.
        """
        if not isinstance(request, dict) or request != {"patient": "relax"}:
            raise ValueError(f"the cable robot's config takes {{'patient': 'relax'}}, got {request!r}")
        self._relax_until_s = self.sim.t_s + RELAX_HINT_TTL_S  # plain assignment: safe from Zenoh's thread
        return {"patient": "relax", "applies_to": "next session", "expires_in_s": RELAX_HINT_TTL_S}

    def read(self) -> tuple[float, ...]:
        return tuple(self.sim.measure())

    def write(self, command: tuple[float, ...] | None, flags: int = 0) -> None:
        if self.patient == "effort" and (command is not None) != self._effort:
            self._effort = command is not None
            if self._effort:
                until, self._relax_until_s = self._relax_until_s, None
                self._relaxed_session = until is not None and self.sim.t_s <= until
                if not self._relaxed_session:
                    self.sim.start_patient_effort(ease_in_s=CABLE_EFFORT_EASE_IN_S)
            else:
                self._relaxed_session = False
                self.sim.relax_patient()
        self.sim.apply(command)

    def advance(self, duration_s: float) -> None:
        self.sim.advance(duration_s)


def parse_knee_patient(text: str) -> PatientModel:
    """A knee-exo wearer from the command line.

    ``swing:W[:WEAKNESS]`` swings at ``W`` rad/s with that share of strength lost
    (default 0.5); ``relaxed`` produces no muscle torque (passive mode).

    Examples
    --------
    >>> parse_knee_patient("swing:3.8:0.6").frequency_rad_s
    3.8
    >>> parse_knee_patient("relaxed").active
    False
    """
    parts = text.split(":")
    try:
        if parts[0] == "relaxed" and len(parts) == 1:
            return PatientModel(active=False)
        if parts[0] == "swing" and len(parts) in (2, 3):
            weakness = float(parts[2]) if len(parts) == 3 else 0.5
            return PatientModel(frequency_rad_s=float(parts[1]), weakness=weakness)
    except ValueError as exc:
        raise ValueError(f"bad knee-exo patient {text!r}: {exc}") from None
    raise ValueError(f"bad knee-exo patient {text!r}: use swing:W[:WEAKNESS] or relaxed")


def parse_leg_parameters(text: str) -> LegParameters:
    """The simulated patient's 3-DOF leg from the command line: ``K1=210,C2=18,...``.

    Any of the 9 parameters (K1 K2 K3 [N m/rad], C1 C2 C3 [N m s/rad],
    J1 J2 J3 [kg m^2]), each at most once; Table 3's nominal values for the rest.

    Raises
    ------
    ValueError
        An unknown name, a repeated one, or a value that is not a positive finite number.

    Examples
    --------
    >>> leg = parse_leg_parameters("K1=210, C2=18")
    >>> leg.K1, leg.C2, leg.K2 == TABLE3_NOMINAL.K2
    (210.0, 18.0, True)
    """
    values = TABLE3_NOMINAL.as_dict()
    seen: set[str] = set()
    for item in text.split(","):
        name, sep, raw = item.partition("=")
        name = name.strip()
        if not sep or name not in PARAMETER_NAMES:
            raise ValueError(f"bad leg parameter {item.strip()!r}: use NAME=VALUE with NAME one of {' '.join(PARAMETER_NAMES)}")
        if name in seen:
            raise ValueError(f"leg parameter {name} given twice")
        seen.add(name)
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"leg parameter {name}={raw.strip()!r}: must be a positive number")
        values[name] = value
    return LegParameters(**values)


def make_plant(kind: str, *, period_s: float, profile: dict | None = None, patient: str = "none", seed: int = 0,
               leg: LegParameters | None = None) -> Plant:
    """Build the simulated plant of a device kind.

    Parameters
    ----------
    kind : str
        ``"pneumatic"``, ``"knee_exo"`` or ``"cable"``.
    period_s : float
        Control period (the PWM period for the pneumatic rig).
    profile : dict, optional
        A rig profile (``hardware/profiles``) [seed-002].
    patient : str
        The patient model: for the pneumatic rig a voluntary force
        (:meth:`VoluntaryForce.parse`), for the knee exoskeleton
        :func:`parse_knee_patient` (``none`` means ``swing:3.8``), for the cable
        robot ``effort`` (``none``) or ``relaxed``.
    leg : LegParameters, optional
        The pneumatic rig's simulated patient's 3-DOF leg in the identification
        set-up [Table 3 nominal]; refused for the other kinds.
    """
    if leg is not None and kind != "pneumatic":
        raise ValueError(f"a 3-DOF leg is the pneumatic rig's (identification set-up), not the {kind}'s")
    if kind == "cable":
        return SimulatedCableRobot(CableRobotConfig(period_s=period_s, seed=seed), "effort" if patient == "none" else patient)
    if kind == "knee_exo":
        wearer = parse_knee_patient("swing:3.8" if patient == "none" else patient)
        return SimulatedKneeExo(KneeExoSimConfig(period_s=period_s, seed=seed), wearer)
    if kind != "pneumatic":
        raise ValueError(f"no simulator for device kind {kind!r} yet")
    config = PneumaticRigConfig.from_profile(profile or "seed-002", period_s=period_s, seed=seed)
    return SimulatedPneumaticRig(config, VoluntaryForce.parse(patient), leg or TABLE3_NOMINAL)
