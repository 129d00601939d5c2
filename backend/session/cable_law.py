"""The cable robot's session law (seed 001): torque estimation, impedance law,
exact cable-force distribution, per sample.

Wraps :class:`backend.resist.controller.CableController` for the session loop:
the state frame is the robot's measurement (joint angles and rates, the torque
sensors' tau_net of the previous sample, the applied tensions); the command is
the four tensions, always within the session's force limits and step limit.
The session ends when a joint leaves the patient's range of motion or the
cables' joint torque exceeds the patient's limit; the robot's safe state ramps
every cable down to its minimum tension.

The live opposition shares use the reading of the offline headline
(:mod:`backend.resist.opposition`): ``opposition_share`` is the share of samples
with ``tau_p . tau_cable < 0``, ``opposition_share_hip`` and
``opposition_share_knee`` the shares with opposite signs at each joint. Live, the
patient's torque is eq. 14's estimate tau_p_hat(k), which is the torque of
sample k-1, so it is compared with the cables' torque of sample k-1: the shares
run one sample behind, like the torque sensors, and they are not biased by the
law's own lag (comparing tau_p_hat(k) with the torque commanded at k would count
a lag-compensated law as wrong at every sign change it anticipated).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from backend.resist.controller import CableController, ControllerConfig
from backend.resist.force_distribution import ForceLimits
from backend.resist.impedance import ImpedanceGains
from backend.session.law import LawFault
from hardware.plants.cable_leg import ReferenceMotion

__all__ = ["CableLawSpec", "CableLaw", "MotionThenRest", "RangeError", "cable_law_spec", "session_range", "ROM_MARGIN_RAD"]

#: A joint may pass the patient's range of motion by this much before the session
#: faults: a resisted motion's tracking error. The simulated effort patient's knee
#: overshoots full extension by 1-2 deg at the end of each resisted cycle, 2.9 deg at
#: worst in 80 sessions run in rotation offline (docs/ARCHITECTURE.md, "The effort
#: patient of the cable robot eases in"); about 6 deg.
ROM_MARGIN_RAD = 0.1
_JOINTS = ("hip", "knee")


@dataclass(frozen=True)
class CableLawSpec:
    """Everything the cable law needs (picklable).

    Parameters
    ----------
    gains : ImpedanceGains
        Mode and gains of eqs. 21-25.
    limits : ForceLimits
        F_min, F_max, dF_max: the patient's and the device's, the narrower.
    rom_rad : ((lo, hi), (lo, hi))
        The patient's hip and knee range of motion.
    max_torque_Nm : float
        The patient's joint-torque limit (for the cables' torque at each joint).
    innate_fit : dict or None
        The patient's calibrated tau_m (``InnateTorqueFit.to_dict()``), if any.
    reference : ReferenceMotion or MotionThenRest, optional
        The motion the passive and assisted modes track (default: eq. 43).
    lag_compensation : {"none", "predict"}
        What the law's torque term acts on: eq. 18's tau_p_hat (the paper) or its
        one-step prediction (:data:`backend.resist.controller.LAG_COMPENSATIONS`).
    """

    gains: ImpedanceGains
    limits: ForceLimits
    rom_rad: tuple[tuple[float, float], tuple[float, float]]
    max_torque_Nm: float
    innate_fit: dict | None = None
    reference: object = None
    lag_compensation: str = "none"

    kind = "cable"
    channels = (
        "t_s",
        "theta_hip_rad",
        "theta_knee_rad",
        "theta_d_hip_rad",
        "theta_d_knee_rad",
        "tau_patient_hip_Nm",
        "tau_patient_knee_Nm",
        "tau_cable_hip_Nm",
        "tau_cable_knee_Nm",
        "tau_d_hip_Nm",
        "tau_d_knee_Nm",
        "f1_N",
        "f2_N",
        "f3_N",
        "f4_N",
        "sign_product_hip",
        "sign_product_knee",
        "opposition_share",
        "opposition_share_hip",
        "opposition_share_knee",
    )
    viewer_channels = channels

    def controller_config(self, period_s: float) -> ControllerConfig:
        fit = None
        if self.innate_fit is not None:
            from backend.resist.calibration import InnateTorqueFit

            fit = InnateTorqueFit.from_dict(self.innate_fit)
        extra = {} if self.reference is None else {"reference": self.reference}
        return ControllerConfig(
            gains=self.gains, limits=self.limits, period_s=period_s, range_of_motion_rad=self.rom_rad, innate_fit=fit,
            lag_compensation=self.lag_compensation, **extra
        )

    def build(self, period_s: float) -> "CableLaw":
        return CableLaw(self, period_s)


class CableLaw:
    """One :meth:`CableController.step` per state frame, plus the patient's limits.

    Raises
    ------
    ValueError
        At construction (``GainError``, ``LimitsError``, ``GeometryError``,
        ``ConfigError``): a configuration refused before any motion.
    """

    def __init__(self, spec: CableLawSpec, period_s: float):
        self.spec = spec
        self.controller = CableController(spec.controller_config(period_s))
        self._rom = tuple((lo - ROM_MARGIN_RAD, hi + ROM_MARGIN_RAD) for lo, hi in spec.rom_rad)
        self._tau_cable_prev = None  # the cables' torque of the previous sample
        self._compared = 0
        self._opposing = 0  # samples with tau_p . tau_cable < 0
        self._opposing_hip = 0
        self._opposing_knee = 0

    def set_gains(self, gains: Mapping[str, float]) -> None:
        raise LawFault("the cable robot's gains are set at session start; start a new session to change them")

    def control(self, values: tuple[float, ...], t_s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        theta = (values[1], values[2])
        for joint, angle, (lo, hi), (plo, phi) in zip(_JOINTS, theta, self._rom, self.spec.rom_rad):
            if not lo <= angle <= hi:
                raise LawFault(
                    f"{joint} angle {math.degrees(angle):.0f} deg outside the patient's range "
                    f"{math.degrees(plo):.0f}..{math.degrees(phi):.0f} deg"
                )
        out = self.controller.step(values)
        for joint, torque in zip(_JOINTS, out.tau_cable_Nm):
            if abs(torque) > self.spec.max_torque_Nm:
                raise LawFault(f"cable torque at the {joint} {torque:.1f} N m beyond the patient's limit {self.spec.max_torque_Nm:.0f} N m")
        # tau_p_hat(k) is the patient's torque of sample k-1: judge it against the cables' torque of k-1.
        prev = self._tau_cable_prev
        if prev is not None:
            p1, p2 = out.tau_p_hat_Nm
            self._compared += 1
            self._opposing += p1 * prev[0] + p2 * prev[1] < 0
            self._opposing_hip += p1 * prev[0] < 0
            self._opposing_knee += p2 * prev[1] < 0
        self._tau_cable_prev = out.tau_cable_Nm
        n = self._compared
        share, share_hip, share_knee = (
            (self._opposing / n, self._opposing_hip / n, self._opposing_knee / n) if n else (0.0, 0.0, 0.0)
        )
        f1, f2, f3, f4 = out.forces_N
        row = (
            t_s,
            theta[0],
            theta[1],
            out.theta_d_rad[0],
            out.theta_d_rad[1],
            out.tau_p_hat_Nm[0],
            out.tau_p_hat_Nm[1],
            out.tau_cable_Nm[0],
            out.tau_cable_Nm[1],
            out.tau_d_Nm[0],
            out.tau_d_Nm[1],
            f1,
            f2,
            f3,
            f4,
            out.sign_product[0],
            out.sign_product[1],
            share,
            share_hip,
            share_knee,
        )
        return (f1, f2, f3, f4), row


@dataclass(frozen=True)
class MotionThenRest:
    """A reference motion for ``duration_s``, then at rest where it ended (the calibration manoeuvre).

    Its cycles end at rest, so holding the end pose is smooth; the session is
    stopped by the backend once the manoeuvre is over, and until then the leg
    waits instead of starting another cycle.

    Examples
    --------
    >>> m = MotionThenRest(ReferenceMotion(), 2.0)
    >>> m.at(2.5) == m.at(2.0), [round(v, 4) for v in m.at(1.0)[0]]
    (True, [-1.0472, 0.7854])
    """

    motion: ReferenceMotion
    duration_s: float

    def at(self, t_s: float):
        return self.motion.at(min(t_s, self.duration_s))

    def angle_range_rad(self):
        return self.motion.angle_range_rad()


class RangeError(ValueError):
    """A session's range of motion outside the patient's."""


def session_range(name: str, asked_deg, patient_deg) -> tuple[float, float]:
    """The session's range of one joint: the patient's, or a narrower one inside it [deg].

    Raises
    ------
    RangeError
        If ``asked_deg`` leaves the patient's range (the message names ``name``).

    Examples
    --------
    >>> session_range("knee_rom_deg", None, [0.0, 135.0])
    (0.0, 135.0)
    >>> session_range("knee_rom_deg", (10.0, 90.0), [0.0, 135.0])
    (10.0, 90.0)
    """
    lo, hi = float(patient_deg[0]), float(patient_deg[1])
    if asked_deg is None:
        return lo, hi
    a, b = float(asked_deg[0]), float(asked_deg[1])
    if a < lo or b > hi:
        raise RangeError(f"{name} [{a:g}, {b:g}] deg leaves the patient's range [{lo:g}, {hi:g}] deg")
    return a, b


def cable_law_spec(
    *, mode: str, settings, device_info: dict, patient_limits: dict, innate_fit: dict | None = None, reference=None
) -> CableLawSpec:
    """The cable law for a session, every check done now (before any motion).

    Parameters
    ----------
    mode : str
    settings : backend.session.schemas.CableSettings
    device_info : dict
        The robot's ``info`` (its hard force limit).
    patient_limits : dict
        ``rom_deg`` (hip, knee), ``max_interaction_force_N``, ``max_joint_torque_Nm``.
    innate_fit : dict, optional
        The patient's calibrated tau_m.
    reference : ReferenceMotion or MotionThenRest, optional
        The tracked motion (default eq. 43); the calibration manoeuvre passes its own.

    Raises
    ------
    ValueError
        Infeasible force limits, gains out of range, a singular cable geometry
        over the range of motion, or a reference motion outside it.
    """
    hard_max = float(device_info.get("hard_limits", {}).get("force_N", [0.0, math.inf])[1])
    f_max = min(settings.f_max_N, hard_max, float(patient_limits["max_interaction_force_N"]))
    limits = ForceLimits(f_min_N=settings.f_min_N, f_max_N=f_max, df_max_N=settings.df_max_N)
    impedance = {"M_d": settings.M_d_Nms2_per_rad, "C_d": settings.C_d_Nms_per_rad, "K_d": settings.K_d_Nm_per_rad}
    if mode in ("passive", "calibration"):  # the calibration manoeuvre: passive, eq. 44
        gains = ImpedanceGains.passive(**impedance)
    elif mode == "active-assisted":
        gains = ImpedanceGains.active_assisted(alpha=settings.alpha, K_tau=settings.K_tau, **impedance)
    else:
        gains = ImpedanceGains.active_resistive(alpha=settings.alpha, K_tau=settings.K_tau, N_d=settings.N_d, **impedance)
    hip = session_range("hip_rom_deg", settings.hip_rom_deg, patient_limits["rom_deg"]["hip"])
    knee = session_range("knee_rom_deg", settings.knee_rom_deg, patient_limits["rom_deg"]["knee"])
    # The robot's joints: hip flexion is negative in the paper's frame (eq. 43: 0 -> -60 deg).
    rom_rad = (
        (math.radians(-hip[1]), math.radians(-hip[0])),
        (math.radians(knee[0]), math.radians(knee[1])),
    )
    spec = CableLawSpec(gains=gains, limits=limits, rom_rad=rom_rad,
                        max_torque_Nm=float(patient_limits["max_joint_torque_Nm"]), innate_fit=innate_fit,
                        reference=reference, lag_compensation=settings.lag_compensation)
    spec.build(float(device_info.get("period_s", 0.01)))  # the controller's own checks
    return spec
