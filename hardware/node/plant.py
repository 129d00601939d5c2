"""The hardware interface a device node drives: a simulator or a real driver.

Kept apart from the node runtime (as ros2_control keeps hardware interfaces
apart from controllers) so a real driver replaces a simulator without touching
the protocol, the watchdog or the e-stop logic.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Protocol

import numpy as np

from hardware.protocol.schemas import COMMAND_SCHEMAS, STATE_SCHEMAS, FrameSchema
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator
from hardware.sim.emg import CHANNELS as EMG_CHANNELS
from hardware.sim.knee_exo import Contraction, KneeExoSimConfig, KneeExoSimulator, PatientModel
from hardware.sim.patient import VoluntaryForce
from hardware.sim.pneumatic_rig import PneumaticRigConfig, PneumaticRigSimulator

__all__ = ["Plant", "SimulatedPneumaticRig", "SimulatedKneeExo", "SimulatedCableRobot", "parse_knee_patient", "make_plant"]

#: Control period of the cable robot: T of the paper's Table 4.
CABLE_PERIOD_S = 0.01
#: A relax hint the next session has not used by then is dropped (device time, s).
RELAX_HINT_TTL_S = 30.0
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

    def write(self, command: tuple[float, ...] | None) -> None:
        """Apply a command's values, or ``None`` for the safe state."""

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` of physical time pass (a no-op for real hardware)."""

    # Optional: ``configure(request: dict) -> dict``, served on the node's ``config``
    # queryable (a hint to a simulator, e.g. the cable robot's relaxed patient).


class SimulatedPneumaticRig:
    """The servo-pneumatic rig of seed 002 as a :class:`Plant`."""

    kind = "pneumatic"
    state_schema = STATE_SCHEMAS["pneumatic"]
    command_schema = COMMAND_SCHEMAS["pneumatic"]

    def __init__(self, config: PneumaticRigConfig, patient: VoluntaryForce | None = None):
        self.sim = PneumaticRigSimulator(config, patient)
        self.config = config

    def info(self) -> dict:
        c = self.config
        params = {k: v for k, v in asdict(c).items() if k != "geometry"}
        params["geometry"] = asdict(c.geometry)
        half = c.geometry.stroke_m / 2.0
        return {
            "kind": self.kind,
            "firmware": "sim-pneumatic-1",
            "simulated": True,
            "period_s": c.period_s,
            "parameters": params,
            "patient_model": asdict(self.sim.patient),
            "hard_limits": {
                "x_m": [-half, half],
                "force_N": [-1100.0, 1100.0],
                "u_c_N": [-20000.0, 20000.0],
            },
        }

    def read(self) -> tuple[float, ...]:
        return self.sim.measure()

    def write(self, command: tuple[float, ...] | None) -> None:
        self.sim.apply(None if command is None else command[0])

    def advance(self, duration_s: float) -> None:
        self.sim.advance(duration_s)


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

    def write(self, command: tuple[float, ...] | None) -> None:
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

    def write(self, command: tuple[float, ...] | None) -> None:
        if self.patient == "effort" and (command is not None) != self._effort:
            self._effort = command is not None
            if self._effort:
                until, self._relax_until_s = self._relax_until_s, None
                self._relaxed_session = until is not None and self.sim.t_s <= until
                if not self._relaxed_session:
                    self.sim.start_patient_effort()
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


def make_plant(kind: str, *, period_s: float, profile: dict | None = None, patient: str = "none", seed: int = 0) -> Plant:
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
    """
    if kind == "cable":
        return SimulatedCableRobot(CableRobotConfig(period_s=period_s, seed=seed), "effort" if patient == "none" else patient)
    if kind == "knee_exo":
        wearer = parse_knee_patient("swing:3.8" if patient == "none" else patient)
        return SimulatedKneeExo(KneeExoSimConfig(period_s=period_s, seed=seed), wearer)
    if kind != "pneumatic":
        raise ValueError(f"no simulator for device kind {kind!r} yet")
    config = PneumaticRigConfig.from_profile(profile or "seed-002", period_s=period_s, seed=seed)
    return SimulatedPneumaticRig(config, VoluntaryForce.parse(patient))
