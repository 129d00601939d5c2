"""The clinical summary of one recorded session: the numbers a therapist reads afterwards.

:func:`clinical_summary` takes a :class:`~backend.recording.reader.Recording`
(its raw state and command frames, its events and the settings its session
wrote into the metadata) and returns one JSON-ready dict. Pure computation on
the recording's arrays: no database, no HTTP. What needs those (the EMG
figures, the patient's tau_m calibration, the live loop's counters) is passed
in by the caller (:mod:`backend.review.service`).

Choices, in one place
---------------------
* **The session window.** The recorder listens from just before the loop
  starts and stops just after it, so the file holds a few frames before the
  first command (the device in its safe state) and after the last one. Every
  clinical metric is taken over the state frames from the one the first
  command answers to the one the last command answers (``window``); the
  safety counts are the reader's, over the whole file. ``duration_s`` is that
  window's span on the device clock; ``recording_duration_s`` the file's.
* **Range of motion** is reached (min, max, span of the measured angle over
  the window) against *planned*, with ``planned_source`` saying where the plan
  came from: ``"trajectory"`` when the session tracks a reference (the
  pneumatic rig's trajectory, the knee's passive swing, the cable robot's
  eq. 43 motion in passive and active-assisted modes), otherwise the range the
  law enforced (``"patient_limits"``, the patient's narrowed to the device,
  or ``"session_settings"`` for a cable session given its own narrower range).
  ``allowed`` is always the enforced range. The pneumatic rig has no joint
  angle: its "joint" is the piston stroke ``x_m``, in millimetres.
  Angles are in the clinical convention, flexion positive: the cable robot's
  ``theta_hip_rad`` is hip *extension* positive (seed 001's frame, eq. 43
  swings it 0 -> -60 deg), so its hip figures are ``-theta_hip``.
* **Effort** is peak and mean of the absolute value over the window: the
  rig's measured interaction force ``force_N``; the knee's SEA torque
  (``sea_torque_N_m``, the exoskeleton's torque at the knee) and the muscle
  torque (``muscle_torque_N_m``, the simulator's truth; a real device reports
  zeros, and then it is left out); the cable robot's cable torque per joint
  ``B(theta) f`` (the commanded tensions through the cable Jacobian, the
  torque the law reports as ``tau_cable``), the patient torque it estimated
  (eq. 14 and 18, from the recorded sensors, as the law did) and the applied
  tensions.
* **Shares.** Knee: ``assistance_share_pct`` is the exoskeleton's share of the
  torque magnitude at the knee, ``100 sum|tau_sea| / (sum|tau_sea| +
  sum|tau_muscle|)``, and ``assisting_time_pct`` the share of samples (both
  torques non-zero) in which the two push the same way. Cable:
  ``opposition_share_pct`` as the session law counts it live (seed 001's
  headline read as the torque vector, :mod:`backend.resist.opposition`): the
  share of steps with ``tau_p_hat(k) . tau_cable(k-1) < 0`` (the estimate is
  the patient's torque of the step before), and per joint the share with
  opposite signs. It is recomputed from the raw frames with the law's own
  estimator equations, so it matches the live figure.
* **Tracking error** (RMS and largest absolute error), against whatever
  reference the kind has: rig, ``x_m`` against the commanded ``x_c_m``
  answering each state frame (as the reader's summary); knee, the angle against
  the passive swing (passive mode only: in the active modes the knee's
  reference is the knee itself), and the carriage ``motor_position_m``
  against the setpoint ``x_m_command_m`` the device reports in the same frame;
  cable, each joint against the eq. 43 reference in passive and
  active-assisted modes (active-resistive follows its own delayed state).
  Reference times are the law's: the knee's ``t = (seq - seq0) T``, the cable
  controller's ``t = k T`` with ``k`` = command number - 1.
* **EMG** per muscle in volts (RMS of the filtered signal, peak and mean of
  the envelope, :mod:`backend.emg.views`), and in %MVC beside them when the
  caller passes the patient's reference contraction (the newest finished
  before the session started, :func:`backend.emg.reference_service.reference_for_session`):
  ``rms_pct_mvc`` is the RMS over the reference's RMS, the envelope figures
  over its mean envelope (:func:`backend.emg.mvc.percent_fields`), the
  reference itself under ``emg.reference`` and ``emg_normalisation`` is
  ``"mvc"``. Without one, ``emg_normalisation`` is ``"none"`` (volts only;
  null where the kind records no EMG).
* **Safety** counts are the reader's over the whole file (lost, repeated or
  reordered, undecodable frames, commands without their state frame, a
  truncated file), the frames with a non-finite value, the frames of the
  window (after its first, sent before any command arrived) flagged safe
  state, watchdog tripped, e-stop latched or sensor fault, and what the live
  loop's validator rejected (stale, NaN, out of range: those frames never
  reach the recording), from the session row.
* **Headline** is a flat dict with the same keys for every session of a kind
  (None where a figure does not apply): the progress view's columns.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from hardware.protocol.frames import StateFlags

__all__ = [
    "SUMMARY_VERSION",
    "EMG_NORMALISATION",
    "EMG_NORMALISATION_MVC",
    "HEADLINE_KEYS",
    "clinical_summary",
    "span_of_planned_pct",
]

#: Bumped when the summary's content changes: stored summaries of another version are recomputed.
#: 3: EMG in %MVC beside volts when the patient has a reference contraction.
SUMMARY_VERSION = 3
#: How EMG amplitudes are scaled without a reference contraction: not at all (volts).
EMG_NORMALISATION = "none"
#: ... and with one: as a percentage of the patient's MVC.
EMG_NORMALISATION_MVC = "mvc"

_EMG_MUSCLES = ("rectus_femoris", "vastus_medialis", "vastus_lateralis")

#: The progress view's columns per device kind (every headline has exactly these keys).
HEADLINE_KEYS: dict[str, tuple[str, ...]] = {
    "pneumatic": (
        "duration_s",
        "stroke_min_mm", "stroke_max_mm", "stroke_span_mm", "stroke_span_of_planned_pct",
        "peak_interaction_force_N", "mean_abs_interaction_force_N",
        "tracking_error_rms_mm",
        "lost_frames", "fault_events", "estop_events",
    ),
    "knee_exo": (
        "duration_s",
        "knee_min_deg", "knee_max_deg", "knee_span_deg", "knee_span_of_planned_pct",
        "peak_exo_torque_N_m", "mean_abs_exo_torque_N_m", "peak_muscle_torque_N_m", "mean_abs_muscle_torque_N_m",
        "assistance_share_pct",
        "knee_tracking_error_rms_deg", "carriage_tracking_error_rms_mm",
        *(f"emg_{m}_rms_V" for m in _EMG_MUSCLES),
        *(f"emg_{m}_rms_pct_mvc" for m in _EMG_MUSCLES),
        "lost_frames", "fault_events", "estop_events",
    ),
    "cable": (
        "duration_s",
        "hip_min_deg", "hip_max_deg", "hip_span_deg", "hip_span_of_planned_pct",
        "knee_min_deg", "knee_max_deg", "knee_span_deg", "knee_span_of_planned_pct",
        "peak_cable_torque_hip_N_m", "peak_cable_torque_knee_N_m",
        "mean_abs_cable_torque_hip_N_m", "mean_abs_cable_torque_knee_N_m",
        "peak_patient_torque_hip_N_m", "peak_patient_torque_knee_N_m",
        "peak_cable_tension_N",
        "opposition_share_pct",
        "hip_tracking_error_rms_deg", "knee_tracking_error_rms_deg",
        "lost_frames", "fault_events", "estop_events",
    ),
}

_FLAG_COUNTS = (
    ("safe_state_frames", StateFlags.SAFE_STATE),
    ("watchdog_tripped_frames", StateFlags.WATCHDOG_TRIPPED),
    ("estop_latched_frames", StateFlags.ESTOP_LATCHED),
    ("sensor_fault_frames", StateFlags.SENSOR_FAULT),
)


# -- small pure helpers -------------------------------------------------------------------------
def _num(value) -> float | None:
    """A finite float, or None (JSON has no NaN)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _finite(values) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values[np.isfinite(values)]


def span_of_planned_pct(reached_span: float | None, planned_span: float | None) -> float | None:
    """Reached span as a percentage of the planned span (None without a planned span).

    Examples
    --------
    >>> span_of_planned_pct(45.0, 60.0)
    75.0
    >>> span_of_planned_pct(3.0, 0.0) is None
    True
    """
    if reached_span is None or planned_span is None or planned_span <= 0:
        return None
    return 100.0 * reached_span / planned_span


def _rom(values, unit: str, *, planned=None, planned_source=None, allowed=None, allowed_source=None) -> dict:
    """One joint's range of motion: reached over the window, planned and allowed, in ``unit``."""
    v = _finite(values)
    reached = (float(v.min()), float(v.max())) if len(v) else (None, None)
    span = reached[1] - reached[0] if len(v) else None
    planned = tuple(planned) if planned is not None else (None, None)
    planned_span = planned[1] - planned[0] if planned[0] is not None else None
    allowed = tuple(allowed) if allowed is not None else (None, None)
    return {
        "unit": unit,
        f"reached_min_{unit}": _num(reached[0]),
        f"reached_max_{unit}": _num(reached[1]),
        f"reached_span_{unit}": _num(span),
        f"planned_min_{unit}": _num(planned[0]),
        f"planned_max_{unit}": _num(planned[1]),
        f"planned_span_{unit}": _num(planned_span),
        "planned_source": planned_source if planned[0] is not None else None,
        f"allowed_min_{unit}": _num(allowed[0]),
        f"allowed_max_{unit}": _num(allowed[1]),
        "allowed_source": allowed_source if allowed[0] is not None else None,
        "span_of_planned_pct": _num(span_of_planned_pct(span, planned_span)),
        "samples": int(len(v)),
    }


def _effort(values, suffix: str, unit: str, source: str) -> dict:
    """Peak and mean of ``|values|`` (finite ones), keys ending in ``suffix`` (``N``, ``N_m``)."""
    a = np.abs(_finite(values))
    return {
        "unit": unit,
        "source": source,
        f"peak_abs_{suffix}": _num(a.max()) if len(a) else None,
        f"mean_abs_{suffix}": _num(a.mean()) if len(a) else None,
        "samples": int(len(a)),
    }


def _tracking(error, suffix: str, unit: str, reference: str) -> dict:
    """RMS and largest ``|error|`` (finite samples), keys ending in ``suffix`` (``mm``, ``deg``)."""
    e = _finite(error)
    return {
        "unit": unit,
        "reference": reference,
        f"rms_{suffix}": _num(np.sqrt(np.mean(e * e))) if len(e) else None,
        f"max_abs_{suffix}": _num(np.abs(e).max()) if len(e) else None,
        "samples": int(len(e)),
    }


def _rows_of(state_seq: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Index of the state row with each ``wanted`` sequence number, -1 where there is none."""
    wanted = np.asarray(wanted, dtype=np.int64)
    if len(state_seq) == 0:
        return np.full(len(wanted), -1, dtype=np.int64)
    order = np.argsort(state_seq, kind="stable")
    ordered = state_seq[order]
    pos = np.clip(np.searchsorted(ordered, wanted), 0, len(ordered) - 1)
    return np.where(ordered[pos] == wanted, order[pos], -1)


def _deg(rad) -> tuple[float, float] | None:
    if rad is None:
        return None
    return (math.degrees(float(rad[0])), math.degrees(float(rad[1])))


class _Window:
    """The state frames from the first command's to the last command's, and every command.

    Attributes
    ----------
    state : dict of str to ndarray
        State columns over the window (copies).
    command : dict of str to ndarray
        Every recorded command, in file order.
    rows : ndarray of int
        For each command, the index into ``state`` of the frame it answers (-1: not recorded).
    """

    def __init__(self, arrays: dict[str, dict[str, np.ndarray]]):
        st, cm = arrays["state"], arrays["command"]
        if len(cm["seq"]):
            lo, hi = int(cm["state_seq"].min()), int(cm["state_seq"].max())
            keep = (st["seq"] >= lo) & (st["seq"] <= hi)
        else:
            keep = np.zeros(len(st["seq"]), dtype=bool)
        self.state = {k: np.asarray(v)[keep] for k, v in st.items()}
        self.command = {k: np.asarray(v) for k, v in cm.items()}
        self.rows = _rows_of(self.state["seq"], self.command["state_seq"])
        self.n = int(np.count_nonzero(keep))

    def paired(self, state_channel: str, command_channel: str) -> tuple[np.ndarray, np.ndarray]:
        """``(state value, command value)`` per command whose state frame is in the window."""
        ok = self.rows >= 0
        return self.state[state_channel][self.rows[ok]], self.command[command_channel][ok]

    @property
    def duration_s(self) -> float:
        t = self.state["t_ns"]
        return float((t[-1] - t[0]) * 1e-9) if len(t) else 0.0


# -- per kind ------------------------------------------------------------------------------------
def _pneumatic(w: _Window, meta: dict, mode: str, notes: list[str], **_: Any) -> dict:
    from backend.stability.enforcement import planned_stroke_range_m

    trajectory = meta.get("trajectory") or {}
    planned = None
    if trajectory.get("kind") in ("hold", "step", "sine"):
        lo, hi = planned_stroke_range_m(trajectory["kind"], trajectory.get("amplitude_m", 0.0))
        planned = (lo * 1e3, hi * 1e3)
    allowed = (meta.get("limits") or {}).get("x_c_m")
    rom = {"stroke": _rom(w.state["x_m"] * 1e3, "mm", planned=planned, planned_source="trajectory",
                          allowed=None if allowed is None else (allowed[0] * 1e3, allowed[1] * 1e3),
                          allowed_source="patient_limits")}
    effort = {"interaction_force": _effort(w.state["force_N"], "N", "N", "force_N: measured interaction force")}
    if mode == "identification":
        # Seed 003's set-up: x_m is the foot's displacement under a force reference, there is no position setpoint.
        notes.append("an identification session: the rig applied a random force to the sole; no position to track")
        tracking = {"piston_position": None}
    else:
        x, x_c = w.paired("x_m", "x_c_m")
        tracking = {"piston_position": _tracking((x - x_c) * 1e3, "mm", "mm",
                                                 "x_c_m: the admittance-shaped setpoint commanded for each state frame")}
    head = {
        "stroke_min_mm": rom["stroke"]["reached_min_mm"],
        "stroke_max_mm": rom["stroke"]["reached_max_mm"],
        "stroke_span_mm": rom["stroke"]["reached_span_mm"],
        "stroke_span_of_planned_pct": rom["stroke"]["span_of_planned_pct"],
        "peak_interaction_force_N": effort["interaction_force"]["peak_abs_N"],
        "mean_abs_interaction_force_N": effort["interaction_force"]["mean_abs_N"],
        "tracking_error_rms_mm": tracking["piston_position"]["rms_mm"] if tracking["piston_position"] else None,
    }
    return {"range_of_motion": rom, "effort": effort, "shares": None, "tracking": tracking, "headline": head}


def _knee(w: _Window, meta: dict, mode: str, notes: list[str], period_s: float | None, **_: Any) -> dict:
    assist = meta.get("assist") or {}
    allowed = _deg((meta.get("limits") or {}).get("knee_rom_rad"))
    if mode == "passive" and {"mean_rad", "amplitude_rad"} <= assist.keys():
        planned = _deg((assist["mean_rad"] - assist["amplitude_rad"], assist["mean_rad"] + assist["amplitude_rad"]))
        source = "trajectory"
    else:
        planned, source = allowed, "patient_limits"
    angle_deg = np.degrees(w.state["knee_angle_rad"])
    rom = {"knee": _rom(angle_deg, "deg", planned=planned, planned_source=source,
                        allowed=allowed, allowed_source="patient_limits")}

    sea, muscle = w.state["sea_torque_N_m"], w.state["muscle_torque_N_m"]
    effort = {"exo_torque": _effort(sea, "N_m", "N m", "sea_torque_N_m: the SEA's torque at the knee")}
    measured_muscle = bool(np.any(_finite(muscle) != 0.0))
    if measured_muscle:
        effort["muscle_torque"] = _effort(muscle, "N_m", "N m", "muscle_torque_N_m: the patient's net muscle torque")
    else:
        effort["muscle_torque"] = None
        notes.append("the device reports no muscle torque (all zero): assistance share not computed")

    shares = {"assistance_share_pct": None, "assisting_time_pct": None, "samples": 0}
    both = np.isfinite(sea) & np.isfinite(muscle)
    if measured_muscle and both.any():
        s, m = np.abs(sea[both]), np.abs(muscle[both])
        total = s.sum() + m.sum()
        pushing = (sea[both] != 0) & (muscle[both] != 0)
        shares = {
            "assistance_share_pct": _num(100.0 * s.sum() / total) if total > 0 else None,
            "assisting_time_pct": _num(100.0 * np.mean(np.sign(sea[both][pushing]) == np.sign(muscle[both][pushing])))
            if pushing.any() else None,
            "samples": int(both.sum()),
        }

    tracking: dict[str, dict | None] = {"knee_angle": None}
    if mode == "passive" and period_s and {"frequency_rad_s", "amplitude_rad", "mean_rad"} <= assist.keys():
        from backend.assist.controller import PassiveTrajectory

        swing = PassiveTrajectory(assist["frequency_rad_s"], assist["amplitude_rad"], assist["mean_rad"])
        seq = w.command["seq"]
        # The loop's t = (seq - seq0) T, seq0 the state frame of command 1 (the first the loop answered).
        first = np.flatnonzero(seq == 1)
        seq0 = int(w.command["state_seq"][first[0] if len(first) else 0]) if len(seq) else 0
        if not len(first) and len(seq):
            notes.append("the recording misses command 1: the passive swing's time is taken from the first recorded one")
        ok = w.rows >= 0
        t_s = (w.command["state_seq"][ok] - seq0) * period_s
        reference = np.array([swing.at(float(t))[0] for t in t_s])
        error_deg = np.degrees(w.state["knee_angle_rad"][w.rows[ok]] - reference)
        tracking["knee_angle"] = _tracking(error_deg, "deg", "deg", "the passive swing mean + A sin(w t), ramped in over 2 s")
    tracking["carriage"] = _tracking((w.state["motor_position_m"] - w.state["x_m_command_m"]) * 1e3, "mm", "mm",
                                     "x_m_command_m: the carriage setpoint the device applies in the same frame")
    head = {
        "knee_min_deg": rom["knee"]["reached_min_deg"],
        "knee_max_deg": rom["knee"]["reached_max_deg"],
        "knee_span_deg": rom["knee"]["reached_span_deg"],
        "knee_span_of_planned_pct": rom["knee"]["span_of_planned_pct"],
        "peak_exo_torque_N_m": effort["exo_torque"]["peak_abs_N_m"],
        "mean_abs_exo_torque_N_m": effort["exo_torque"]["mean_abs_N_m"],
        "peak_muscle_torque_N_m": effort["muscle_torque"]["peak_abs_N_m"] if effort["muscle_torque"] else None,
        "mean_abs_muscle_torque_N_m": effort["muscle_torque"]["mean_abs_N_m"] if effort["muscle_torque"] else None,
        "assistance_share_pct": shares["assistance_share_pct"],
        "knee_tracking_error_rms_deg": tracking["knee_angle"]["rms_deg"] if tracking["knee_angle"] else None,
        "carriage_tracking_error_rms_mm": tracking["carriage"]["rms_mm"],
    }
    return {"range_of_motion": rom, "effort": effort, "shares": shares, "tracking": tracking, "headline": head}


def _cable(w: _Window, meta: dict, mode: str, notes: list[str], period_s: float | None, innate_fit: dict | None,
           **_: Any) -> dict:
    from hardware.plants.cable_leg import TABLE2_PATIENT, ReferenceMotion, cable_jacobian, leg_terms

    st, cm = w.state, w.command
    resist = meta.get("resist") or {}
    rom_rad = (meta.get("limits") or {}).get("rom_rad")
    tracks_reference = mode in ("passive", "active-assisted")
    # Clinical convention: hip flexion positive is -theta_hip (seed 001's frame).
    allowed = {}
    if rom_rad:
        allowed["hip"] = (-math.degrees(rom_rad[0][1]), -math.degrees(rom_rad[0][0]))
        allowed["knee"] = _deg(rom_rad[1])
    reference = ReferenceMotion()  # the law's default reference (eq. 43); the calibration passes its own
    if tracks_reference:
        (h_lo, h_hi), (k_lo, k_hi) = reference.angle_range_rad()
        planned = {"hip": (-math.degrees(h_hi), -math.degrees(h_lo)), "knee": _deg((k_lo, k_hi))}
        planned_source = {"hip": "trajectory", "knee": "trajectory"}
    else:
        planned = allowed
        planned_source = {j: "session_settings" if resist.get(f"{j}_rom_deg") else "patient_limits" for j in ("hip", "knee")}
    allowed_source = {j: "session_settings" if resist.get(f"{j}_rom_deg") else "patient_limits" for j in ("hip", "knee")}
    if mode == "calibration":
        planned = {}
        notes.append("calibration manoeuvre: its reference motion is not in the recording (no planned range, no tracking)")
    hip_deg = -np.degrees(st["theta_hip_rad"])
    knee_deg = np.degrees(st["theta_knee_rad"])
    rom = {
        "hip": _rom(hip_deg, "deg", planned=planned.get("hip"), planned_source=planned_source["hip"],
                    allowed=allowed.get("hip"), allowed_source=allowed_source["hip"]),
        "knee": _rom(knee_deg, "deg", planned=planned.get("knee"), planned_source=planned_source["knee"],
                     allowed=allowed.get("knee"), allowed_source=allowed_source["knee"]),
    }

    # Replay the law's torque figures from the raw frames, one per command (one per controller step k).
    fit = None
    if innate_fit is not None:
        from backend.resist.calibration import InnateTorqueFit

        try:
            fit = InnateTorqueFit.from_dict(innate_fit)
        except ValueError as exc:
            notes.append(f"the session's tau_m calibration cannot be read ({exc}): no patient torque estimate")
    leg = TABLE2_PATIENT  # the controller's model (ControllerConfig's default leg)
    th = np.stack([st["theta_hip_rad"], st["theta_knee_rad"]], axis=1)
    om = np.stack([st["omega_hip_rad_per_s"], st["omega_knee_rad_per_s"]], axis=1)
    tau_net = np.stack([st["tau_net_hip_Nm"], st["tau_net_knee_Nm"]], axis=1)
    f_applied = np.stack([st[f"f{i}_N"] for i in range(1, 5)], axis=1)
    f_cmd = np.stack([cm[f"f{i}_N"] for i in range(1, 5)], axis=1)
    n_cmd = len(cm["seq"])
    tau_cable = np.full((n_cmd, 2), np.nan)
    tau_patient = np.full((n_cmd, 2), np.nan)
    jac: dict[int, np.ndarray] = {}

    def b_at(r: int) -> np.ndarray:
        if r not in jac:
            jac[r] = cable_jacobian(th[r])
        return jac[r]

    innate_ok = innate_fit is None or fit is not None
    for j in range(n_cmd):
        r = int(w.rows[j])
        if r < 0 or not np.all(np.isfinite(th[r])):
            continue
        tau_cable[j] = b_at(r) @ f_cmd[j]
        # eq. 14 needs the previous step's state: the frame the previous command answered.
        if j == 0 or cm["seq"][j - 1] != cm["seq"][j] - 1 or w.rows[j - 1] < 0 or not innate_ok:
            continue
        p = int(w.rows[j - 1])
        t1, t2 = float(th[p, 0]), float(th[p, 1])
        w1, w2 = float(om[p, 0]), float(om[p, 1])
        *_, g1, g2 = leg_terms(leg, t1, t2, 0.0, 0.0)
        bf = b_at(p) @ f_applied[r]  # the tensions reported now were applied during the previous step
        m1, m2 = fit.evaluate(t1, t2, w1, w2) if fit is not None else (0.0, 0.0)
        tau_patient[j, 0] = tau_net[r, 0] + leg.C1_Nms_per_rad * w1 + leg.K1_Nm_per_rad * t1 + g1 - bf[0] - m1
        tau_patient[j, 1] = tau_net[r, 1] + leg.C2_Nms_per_rad * w2 + leg.K2_Nm_per_rad * t2 + g2 - bf[1] - m2

    effort = {
        "cable_torque_hip": _effort(tau_cable[:, 0], "N_m", "N m", "B(theta) f: the commanded tensions' torque at the hip"),
        "cable_torque_knee": _effort(tau_cable[:, 1], "N_m", "N m", "B(theta) f: the commanded tensions' torque at the knee"),
        "patient_torque_hip": _effort(tau_patient[:, 0], "N_m", "N m", "tau_p_hat (eqs. 14, 18) at the hip, as the law estimated it"),
        "patient_torque_knee": _effort(tau_patient[:, 1], "N_m", "N m", "tau_p_hat (eqs. 14, 18) at the knee, as the law estimated it"),
        "cable_tension": _effort(f_applied.ravel(), "N", "N", "f1_N..f4_N: the tensions the drives applied"),
    }

    # As the law counts it live (backend.session.cable_law): tau_p_hat(k) is the patient's
    # torque of step k-1, so it is judged against the cables' torque of step k-1.
    # tau_patient[j] is finite only where command j-1 answered the frame before.
    prev_cable = np.full_like(tau_cable, np.nan)
    prev_cable[1:] = tau_cable[:-1]
    counted = np.all(np.isfinite(tau_patient), axis=1) & np.all(np.isfinite(prev_cable), axis=1)
    tp, tc = tau_patient[counted], prev_cable[counted]

    def pct(num, den) -> float | None:
        return _num(100.0 * num / den) if den else None

    n = int(counted.sum())
    shares = {
        "opposition_share_pct": pct(np.sum(np.sum(tp * tc, axis=1) < 0), n),  # the torque vector: the headline
        "opposition_share_hip_pct": pct(np.sum(tp[:, 0] * tc[:, 0] < 0), n),
        "opposition_share_knee_pct": pct(np.sum(tp[:, 1] * tc[:, 1] < 0), n),
        "samples": n,
    }

    tracking: dict[str, dict | None] = {"hip_angle": None, "knee_angle": None}
    if tracks_reference and period_s:
        ok = w.rows >= 0
        k = cm["seq"][ok] - 1  # the controller's step k: command k + 1 answers it
        ref = np.array([reference.at(float(kk) * period_s)[0] for kk in k]).reshape(-1, 2)
        err = np.degrees(th[w.rows[ok]] - ref)
        what = "eq. 43's reference motion at the controller's t = k T"
        tracking = {"hip_angle": _tracking(err[:, 0], "deg", "deg", what), "knee_angle": _tracking(err[:, 1], "deg", "deg", what)}

    def peak(name: str):
        return effort[name]["peak_abs_N_m"]

    head = {
        **{f"{j}_{q}_deg": rom[j][f"reached_{q}_deg"] for j in ("hip", "knee") for q in ("min", "max", "span")},
        "hip_span_of_planned_pct": rom["hip"]["span_of_planned_pct"],
        "knee_span_of_planned_pct": rom["knee"]["span_of_planned_pct"],
        "peak_cable_torque_hip_N_m": peak("cable_torque_hip"),
        "peak_cable_torque_knee_N_m": peak("cable_torque_knee"),
        "mean_abs_cable_torque_hip_N_m": effort["cable_torque_hip"]["mean_abs_N_m"],
        "mean_abs_cable_torque_knee_N_m": effort["cable_torque_knee"]["mean_abs_N_m"],
        "peak_patient_torque_hip_N_m": peak("patient_torque_hip"),
        "peak_patient_torque_knee_N_m": peak("patient_torque_knee"),
        "peak_cable_tension_N": effort["cable_tension"]["peak_abs_N"],
        "opposition_share_pct": shares["opposition_share_pct"],
        "hip_tracking_error_rms_deg": tracking["hip_angle"]["rms_deg"] if tracking["hip_angle"] else None,
        "knee_tracking_error_rms_deg": tracking["knee_angle"]["rms_deg"] if tracking["knee_angle"] else None,
    }
    return {"range_of_motion": rom, "effort": effort, "shares": shares, "tracking": tracking, "headline": head}


_BY_KIND = {"pneumatic": _pneumatic, "knee_exo": _knee, "cable": _cable}


def _emg_section(emg: dict | None, unavailable: str | None, notes: list[str], reference: dict | None) -> dict | None:
    from backend.emg.mvc import percent_fields

    if emg is None:
        if unavailable:
            notes.append(f"EMG: {unavailable}")
        return None
    channels = {}
    for c in emg.get("channels", []):
        figures = {
            "rms_V": _num(c.get("rms")),
            "peak_envelope_V": _num(c.get("peak_envelope")),
            "mean_envelope_V": _num(c.get("mean_envelope")),
        }
        if reference is not None:
            if c["name"] not in (reference.get("mvc_V") or {}):
                notes.append(f"EMG: the reference contraction has no {c['name']}: it stays in volts")
            pct = percent_fields(c["name"], rms_V=figures["rms_V"], peak_envelope_V=figures["peak_envelope_V"],
                                 mean_envelope_V=figures["mean_envelope_V"], reference=reference)
            figures.update({k: _num(v) for k, v in pct.items()})
        channels[c["name"]] = figures
    section = {
        "unit": "V",
        "channels": channels,
        "fs_hz": _num(emg.get("fs_hz")),
        "gaps": emg.get("gaps"),
        "settle_s": _num(emg.get("settle_s")),
    }
    if reference is not None:
        section["reference"] = {
            "id": reference.get("id"),
            "recorded_at": reference.get("recorded_at"),
            "session_id": reference.get("session_id"),
            "window_s": _num(reference.get("window_s")),
            "mvc_V": {k: _num(v) for k, v in (reference.get("mvc_V") or {}).items()},
            "mvc_rms_V": {k: _num(v) for k, v in (reference.get("mvc_rms_V") or {}).items()},
        }
    return section


def _normalisation(emg_section: dict | None, kind: str) -> str | None:
    if emg_section is not None and "reference" in emg_section:
        return EMG_NORMALISATION_MVC
    return EMG_NORMALISATION if emg_section is not None or kind == "knee_exo" else None


def clinical_summary(
    recording,
    *,
    mode: str | None = None,
    emg: dict | None = None,
    emg_unavailable: str | None = None,
    innate_fit: dict | None = None,
    live_stats: dict | None = None,
    emg_reference: dict | None = None,
) -> dict:
    """The clinical summary of one session, JSON-ready.

    Parameters
    ----------
    recording : backend.recording.reader.Recording
        The session's recording; its metadata holds the settings the session
        ran with (mode, period, trajectory or assist/resist settings, limits).
    mode : str, optional
        The session's mode when the metadata lacks it (the row's).
    emg : dict, optional
        The EMG summary of :func:`backend.emg.views.summary_job` (volts).
    emg_unavailable : str, optional
        Why there is no EMG summary for a kind that records EMG.
    innate_fit : dict, optional
        The cable patient's tau_m calibration the session used
        (``InnateTorqueFit.to_dict()``), None when it used none.
    live_stats : dict, optional
        The session row's ``stats`` (the loop's counters: ``rejected``,
        ``missed_deadlines``).
    emg_reference : dict, optional
        The patient's reference contraction for this session
        (:func:`backend.emg.reference_service.as_reference`: ``id``,
        ``recorded_at``, ``session_id``, ``window_s``, ``mvc_V`` and
        ``mvc_rms_V`` per muscle), None without one.

    Returns
    -------
    dict
        ``version``, ``session_id``, ``device_id``, ``device_kind``, ``mode``,
        ``duration_s``, ``recording_duration_s``, ``window``,
        ``range_of_motion``, ``effort``, ``shares``, ``tracking``, ``emg``,
        ``emg_normalisation``, ``events``, ``safety``, ``headline`` (keys
        :data:`HEADLINE_KEYS` of the kind) and ``notes``. Every number is a
        finite float or int, or None where it does not apply; every name
        ends in its unit (``_deg``, ``_mm``, ``_N``, ``_N_m``, ``_V``,
        ``_pct``, ``_s``).

    Raises
    ------
    backend.recording.reader.RecordingError
        The file is not a readable session recording.
    """
    reader_summary = recording.summary()
    meta = recording.metadata
    kind = recording.device_kind
    mode = meta.get("mode") or mode
    period_s = _num(meta.get("period_s"))
    notes: list[str] = []
    w = _Window(recording.arrays())
    if w.n == 0:
        notes.append("no command was sent: the session never ran, so there is nothing to summarise")
    per_kind = _BY_KIND.get(kind)
    body = {"range_of_motion": {}, "effort": {}, "shares": None, "tracking": {}, "headline": {}}
    if per_kind is None:
        notes.append(f"no clinical metrics for device kind {kind!r}")
    else:
        try:
            body = per_kind(w, meta, mode, notes, period_s=period_s, innate_fit=innate_fit)
        except KeyError as exc:  # a recording of another channel layout: the common figures still stand
            notes.append(f"no clinical metrics: the recording has no channel {exc.args[0]!r}")

    emg_section = _emg_section(emg, emg_unavailable, notes, emg_reference)
    events = dict(Counter(str(e.get("kind")) for e in recording.events()))
    arrays = recording.arrays()["state"]
    values = np.stack([arrays[name] for name in recording.state_channels], axis=1) if recording.state_channels else None
    # The window's first frame answers the first command, so it was sent before any command reached the device
    # (still in its safe state, its watchdog tripped): the flag counts start after it.
    flags = w.state["flags"][1:]
    live = live_stats or {}
    safety = {
        "frames": reader_summary["frames"],
        "lost_frames": reader_summary["lost_frames"],
        "repeated_or_reordered_frames": reader_summary["repeated_or_reordered_frames"],
        "undecodable_frames": reader_summary["undecodable_frames"],
        "non_finite_frames": int(np.count_nonzero(~np.all(np.isfinite(values), axis=1))) if values is not None else 0,
        "commands": reader_summary["commands"],
        "commands_unmatched": reader_summary["commands_unmatched"],
        **{name: int(np.count_nonzero(flags & int(bit))) for name, bit in _FLAG_COUNTS},
        "truncated": bool(reader_summary["truncated"]),
        "truncation_reason": reader_summary["truncation_reason"],
        # What the live loop's validator refused (stale, NaN, out of range...): never recorded, counted live.
        "live_rejected": dict(live.get("rejected") or {}),
        "live_missed_deadlines": live.get("missed_deadlines"),
    }
    duration_s = w.duration_s
    headline = {
        "duration_s": duration_s,
        "lost_frames": safety["lost_frames"],
        "fault_events": events.get("fault", 0),
        "estop_events": events.get("estop", 0),
        **body["headline"],
    }
    if kind == "knee_exo":
        channels = (emg_section or {}).get("channels", {})
        for m in _EMG_MUSCLES:
            headline[f"emg_{m}_rms_V"] = channels.get(m, {}).get("rms_V")
            headline[f"emg_{m}_rms_pct_mvc"] = channels.get(m, {}).get("rms_pct_mvc")
    keys = HEADLINE_KEYS.get(kind, tuple(headline))
    headline = {k: headline.get(k) for k in keys}
    return {
        "version": SUMMARY_VERSION,
        "session_id": recording.session_id,
        "device_id": recording.device_id,
        "device_kind": kind,
        "mode": mode,
        "duration_s": duration_s,
        "recording_duration_s": _num(reader_summary["duration_s"]),
        "window": {
            "first_state_seq": int(w.state["seq"][0]) if w.n else None,
            "last_state_seq": int(w.state["seq"][-1]) if w.n else None,
            "state_frames": w.n,
            "commands": int(len(w.command["seq"])),
        },
        "range_of_motion": body["range_of_motion"],
        "effort": body["effort"],
        "shares": body["shares"],
        "tracking": body["tracking"],
        "emg": emg_section,
        "emg_normalisation": _normalisation(emg_section, kind),
        "events": events,
        "safety": safety,
        "headline": headline,
        "notes": notes,
    }
