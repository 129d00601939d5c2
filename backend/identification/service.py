"""Identifications of a patient: validate the records, fit them off the web
process, keep the result in the patient's history.

The fit (seconds for 4 x 20 s at 1 kHz) runs in the compute pool
(:mod:`backend.compute`); the row is written as ``running`` first, so the
history shows it at once, and completed (``done`` or ``failed``) when the fit
returns.
"""

from __future__ import annotations

import io

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.identification.models import Identification
from backend.node_id import owned_by
from backend.identification.records import RecordError, read_record_csv
from backend.identification.subject import SubjectError, subject_from_dict
from backend.patient.models import Patient
from backend.timeutil import utcnow

__all__ = [
    "IdentificationInputError",
    "subject_of",
    "parse_records",
    "fit_job",
    "rig_job",
    "start",
    "finish",
    "history",
    "mark_interrupted",
    "latest_leg",
    "run_of_session",
    "session_excitation",
]

#: Largest upload: four 20 s records at 1 kHz are about 3 MB of CSV.
MAX_RECORDS = 8
MAX_CSV_CHARS = 4_000_000


class IdentificationInputError(ValueError):
    """Records or subject data that cannot be fitted (the message names the record and row)."""


def subject_of(patient: Patient, overrides: dict | None = None) -> dict:
    """The subject mapping of ``rehab identify`` from the patient's anthropometrics.

    Examples
    --------
    >>> p = Patient(anthropometrics={"segments": {s: {"length_m": 0.4, "mass_kg": 5.0, "com_ratio": 0.45}
    ...                                            for s in ("thigh", "shank", "foot")}})
    >>> subject_of(p)["shank_com_ratio"]
    0.45
    """
    segments = (patient.anthropometrics or {}).get("segments", {})
    subject: dict = {}
    for name in ("thigh", "shank", "foot"):
        seg = segments.get(name)
        if seg is None:
            raise IdentificationInputError(f"the patient's anthropometrics have no {name} segment")
        subject[f"{name}_length_m"] = float(seg["length_m"])
        subject[f"{name}_mass_kg"] = float(seg["mass_kg"])
        subject[f"{name}_com_ratio"] = float(seg.get("com_ratio", 0.5))
    subject.update(overrides or {})
    return subject


def parse_records(items: list[tuple[str, str]]):
    """Read and validate ``(configuration, csv_text)`` pairs.

    Raises
    ------
    IdentificationInputError
        An unknown configuration, missing columns, NaN, time that does not
        increase, a displacement beyond the safe limit, too many or too large
        records; the message names the record (``record 2``) and the row.
    """
    if not items:
        raise IdentificationInputError("give at least one record")
    if len(items) > MAX_RECORDS:
        raise IdentificationInputError(f"at most {MAX_RECORDS} records per identification")
    records = []
    for i, (configuration, text) in enumerate(items, start=1):
        if len(text) > MAX_CSV_CHARS:
            raise IdentificationInputError(f"record {i}: larger than {MAX_CSV_CHARS} characters")
        stream = io.StringIO(text)
        stream.name = f"record {i}"
        try:
            records.append(read_record_csv(stream, configuration))
        except (RecordError, ValueError) as exc:
            raise IdentificationInputError(str(exc)) from None
    return records


def fit_job(items: list[tuple[str, str]], subject: dict) -> dict:
    """Parse and fit in a compute worker: the pooled fit and, for comparison as the
    paper does, the 3-parameter foot model per configuration, as JSON-ready
    dictionaries (traces decimated)."""
    from backend.identification.pem import fit_foot_models_by_configuration, fit_pooled

    records = parse_records(items)
    try:
        leg = subject_from_dict(subject)
    except SubjectError as exc:
        raise IdentificationInputError(str(exc)) from None
    pooled = fit_pooled(records, leg)
    foot = fit_foot_models_by_configuration(records)
    return {**pooled.to_dict(traces=True), "foot_model": {label: fit.to_dict() for label, fit in foot.items()}}


def rig_job(plan: dict, subject: dict, progress=None) -> dict:
    """A run on the simulated rig in a compute worker (:func:`backend.identification.rig.run_identification`).

    ``plan`` holds ``configurations`` (a list, or ``None`` to follow the
    suggestions), ``duration_s``, ``truth`` (the simulated patient's K, C, J;
    ``None``: Table 3's nominal values) and ``seed``.  Each
    :class:`~backend.identification.rig.RigProgress` is put, as a dictionary,
    into ``progress`` (a queue proxy, see :mod:`backend.identification.jobs`).
    Returns what :func:`fit_job` returns, plus ``rig`` (the protocol: designs,
    suggestions, truth).

    Raises
    ------
    IdentificationInputError
        A bad plan, or an excitation aborted by the displacement guard (the
        message says where and why); plain, so it survives the trip back from
        the worker.
    """
    from backend.identification.pem import fit_foot_models_by_configuration
    from backend.identification.rig import RigError, parameters_from_dict, run_identification
    from hardware.plants.leg3dof import TABLE3_NOMINAL

    try:
        leg = subject_from_dict(subject)
        truth = TABLE3_NOMINAL if plan.get("truth") is None else parameters_from_dict(plan["truth"])
        report = None if progress is None else (lambda p: progress.put(p.to_dict()))
        run = run_identification(truth, leg, configurations=plan.get("configurations"), duration_s=float(plan["duration_s"]),
                                 seed=int(plan.get("seed", 0)), progress=report)
    except (SubjectError, RigError) as exc:
        raise IdentificationInputError(str(exc)) from None
    foot = fit_foot_models_by_configuration(list(run.records))
    return {**run.result.to_dict(traces=True), "foot_model": {label: fit.to_dict() for label, fit in foot.items()},
            "rig": run.to_dict()}


def start(db: Session, *, patient: Patient, user_id: int, source: str, configurations: list[str],
          backend_node: str | None = None) -> Identification:
    """Write the ``running`` row (committed by the caller with its audit entry).

    ``backend_node`` is the node id of the backend that runs it (:mod:`backend.node_id`).
    """
    row = Identification(
        patient_id=patient.id, created_by=user_id, source=source, status="running", configurations=configurations,
        backend_node=backend_node,
    )
    db.add(row)
    db.flush()
    return row


def finish(
    db: Session, *, identification_id: int, result: dict | None = None, error: str | None = None,
    configurations: list[str] | None = None,
) -> None:
    """Complete a row with its result or its error (and, for a rig run that chose them, its configurations)."""
    row = db.get(Identification, identification_id)
    if row is None:
        return
    if configurations is not None:
        row.configurations = list(configurations)
    row.finished_at = utcnow()
    row.status = "failed" if error else "done"
    row.error = error[:500] if error else None
    row.result = result
    db.commit()


def set_session_ids(db: Session, *, identification_id: int, session_ids: list[str]) -> None:
    """Keep a device run's sessions on its row as they start (so a run that fails half-way lists them)."""
    row = db.get(Identification, identification_id)
    if row is not None:
        row.session_ids = list(session_ids)
        db.commit()


def history(db: Session, *, patient_id: int) -> list[Identification]:
    """The patient's identifications, newest first."""
    return list(
        db.scalars(
            select(Identification).where(Identification.patient_id == patient_id).order_by(Identification.created_at.desc())
        )
    )


def mark_interrupted(db: Session, node_id: str | None = None) -> int:
    """At start-up: this node's rows still ``running`` lost their fit (or device run) with its last process.

    Several backends may share the database: only rows of ``node_id`` (and rows from
    before nodes were recorded) are this backend's; another node's running
    identification is not touched.

    Returns
    -------
    int
        How many rows were marked ``failed``.
    """
    mine = owned_by(Identification.backend_node, node_id)
    rows = list(db.scalars(select(Identification).where(Identification.status == "running", mine)))
    for row in rows:
        row.status, row.error, row.finished_at = "failed", "interrupted: the backend stopped during the fit", utcnow()
    db.commit()
    return len(rows)


def latest_leg(db: Session, *, patient_id: int) -> dict | None:
    """The patient's latest identified leg at the foot, for the stability checks.

    Returns
    -------
    dict or None
        ``{"leg": {mass_kg, damping_N_s_per_m, stiffness_N_per_m}, "leg_std": {...},
        "identification_id", "configuration"}`` from the newest ``done``
        identification, or None when the patient has none.
    """
    row = db.scalars(
        select(Identification)
        .where(Identification.patient_id == patient_id, Identification.status == "done")
        .order_by(Identification.created_at.desc(), Identification.id.desc())
        .limit(1)
    ).first()
    equivalent = (row.result or {}).get("equivalent") if row is not None else None
    if not equivalent:
        return None
    names = ("mass_kg", "damping_N_s_per_m", "stiffness_N_per_m")
    std = equivalent.get("std") or {}
    return {
        "leg": {n: float(equivalent[n]) for n in names},
        "leg_std": {n: float(std.get(n) or 0.0) for n in names},
        "identification_id": row.id,
        "configuration": equivalent.get("configuration"),
    }


def run_of_session(db: Session, *, patient_id: int, session_id: str) -> Identification | None:
    """The device run (identification of source ``device``) a session of mode ``identification`` belongs to."""
    rows = db.scalars(select(Identification).where(Identification.patient_id == patient_id, Identification.source == "device")
                      .order_by(Identification.created_at.desc(), Identification.id.desc()))
    return next((row for row in rows if session_id in (row.session_ids or [])), None)


def _number(value) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def session_excitation(*, session_id: str, metadata: dict | None, gains: dict | None, run: Identification | None) -> dict:
    """What one identification session ran with, for its review: configuration, force gain, excitation design.

    Parameters
    ----------
    session_id : str
    metadata : dict or None
        The recording's metadata (:attr:`backend.recording.reader.Recording.metadata`):
        its ``identification`` (configuration, duration, seed, design, force loop)
        and ``limits`` are what the session was started with. None when the
        recording is gone: the rest then comes from ``gains`` and ``run``.
    gains : dict or None
        The session row's ``gains`` column (``{"identification": {"force_gain_kp": kp}}``).
    run : Identification or None
        The device run the session belongs to (:func:`run_of_session`).

    Returns
    -------
    dict
        ``session_id``; ``configuration`` (``label``, ``angles_deg``) or None;
        ``force_gain_kp`` (the force loop's ``target = r + kp (r - F)``: N per N);
        ``duration_s`` and ``seed`` of the excitation; ``design`` (``band_hz``,
        ``target_peak_m``, ``predicted_peak_m``, ``peak_force_N``, ``n_samples``,
        ``period_s``), ``force_loop`` (``kp_max``, ``spectral_radius``,
        ``force_pole_abs``, ``tau_a_s``, ``air_stiffness_N_per_m``) and
        ``limits`` (``max_force_N``, ``safe_band_m``, ``stroke_m``), each None
        when not known; ``run`` (``identification_id``, ``status``, ``record``,
        ``records``, ``fit_percent``) or None; ``source``: ``"recording"`` or
        ``"session row"`` (where the settings were read).

    Examples
    --------
    >>> out = session_excitation(session_id="s1", metadata=None, gains={"identification": {"force_gain_kp": 10.0}}, run=None)
    >>> out["force_gain_kp"], out["configuration"], out["source"]
    (10.0, None, 'session row')
    """
    meta = metadata or {}
    ident = meta.get("identification") if isinstance(meta.get("identification"), dict) else {}
    stored = ((gains or {}).get("identification") or {}) if isinstance(gains, dict) else {}
    device = ((run.result or {}).get("device") or {}) if run is not None else {}
    index = (run.session_ids or []).index(session_id) if run is not None and session_id in (run.session_ids or []) else None

    configuration = ident.get("configuration")
    if not isinstance(configuration, dict) and index is not None and index < len(run.configurations or []):
        from backend.identification.records import RecordError, parse_configuration

        try:
            configuration = parse_configuration(run.configurations[index]).to_dict()
        except RecordError:
            configuration = None
    force_loop = ident.get("force_loop") if isinstance(ident.get("force_loop"), dict) else None
    kp = _number(stored.get("force_gain_kp"))
    if kp is None and force_loop is not None:
        kp = _number(force_loop.get("kp"))
    if kp is None:
        kp = _number(device.get("force_gain"))
    design = ident.get("design") if isinstance(ident.get("design"), dict) else None
    quality = next((q for q in device.get("quality") or [] if q.get("session_id") == session_id), None)
    return {
        "session_id": session_id,
        "configuration": configuration if isinstance(configuration, dict) else None,
        "force_gain_kp": kp,
        "duration_s": _number(ident.get("duration_s")) if "duration_s" in ident else _number(device.get("duration_s")),
        "seed": ident.get("seed") if isinstance(ident.get("seed"), int) else None,
        "design": None if design is None else {k: design.get(k) for k in (
            "band_hz", "target_peak_m", "predicted_peak_m", "peak_force_N", "n_samples", "period_s")},
        "force_loop": None if force_loop is None else {k: force_loop.get(k) for k in (
            "kp_max", "spectral_radius", "force_pole_abs", "tau_a_s", "air_stiffness_N_per_m")},
        "limits": {k: meta["limits"].get(k) for k in ("max_force_N", "safe_band_m", "stroke_m")}
        if isinstance(meta.get("limits"), dict) else None,
        "run": None if run is None else {
            "identification_id": run.id, "status": run.status, "record": None if index is None else index + 1,
            "records": len(run.configurations or []), "fit_percent": (quality or {}).get("fit_percent")},
        "source": "recording" if ident else "session row",
    }
