"""The identification protocol on the (simulated) rig, configuration by configuration.

Item 3 of the identification issue, for ``003_3819591f1792dd56.txt``: for each
configuration the rig applies a band-limited random force designed from the
previous fit (the nominal parameters before the first), every measured sample
is checked by a :class:`~backend.identification.protocol.DisplacementGuard`
(beyond the safe limit the excitation stops, the rig goes to its safe state and
the run ends with the reason), the record is kept, all records so far are
fitted together (pooled), and the next configuration is suggested.

The rig here is :class:`hardware.sim.leg3dof.Leg3DofSimulator`: the nonlinear
3-DOF leg with the simulated patient's *true* parameters, so the run is checked
against a known truth, in the compute pool and faster than real time. The same
protocol on a pneumatic rig over Zenoh, one recorded session per configuration,
is :mod:`backend.identification.device_run`.

Pure computation: no storage, no HTTP; progress goes to a callback
(:class:`RigProgress`), which the web process relays to the browser
(:mod:`backend.identification.jobs`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from backend.identification.pem import IdentificationError, fit_pooled
from backend.identification.protocol import DisplacementGuard, ProtocolError, design_excitation, suggest_next_configuration
from backend.identification.records import SAFE_DISPLACEMENT_LIMIT_M, Configuration, Record, parse_configuration
from backend.identification.result import IdentificationResult
from backend.identification.subject import Subject
from hardware.plants.leg3dof import PARAMETER_NAMES, TABLE3_NOMINAL, LegParameters
from hardware.sim.leg3dof import Leg3DofConfig, Leg3DofSimulator

__all__ = [
    "RigError",
    "ExcitationAborted",
    "RigProgress",
    "RigRunResult",
    "run_configuration",
    "run_identification",
    "parameters_from_dict",
    "DEFAULT_FIRST_CONFIGURATION",
    "DEFAULT_RECORDS",
    "LIVE_DECIMATION",
    "MIN_DURATION_S",
    "suggest_after",
]

#: Where a run without a configuration list starts: configuration 2 (knee bent
#: 50 deg) gives the vertical force the largest moment arms at hip and knee, so
#: its single-record fit already pins most of K and C (``suggest_next_configuration``
#: then picks the rest).
DEFAULT_FIRST_CONFIGURATION = "2"
#: Records of a run without a configuration list (one per Table 1 configuration's worth).
DEFAULT_RECORDS = 4
#: Live samples sent with the progress: every 10th (100 Hz at 1 kHz), enough to draw.
LIVE_DECIMATION = 10
#: Simulated time between two "exciting" progress reports.
PROGRESS_EVERY_S = 0.25

#: Shortest record of a run: the leg's slow modes are at 0.4-1.2 Hz, so a
#: record must hold a period of them; with less the fit has nothing to stand on.
MIN_DURATION_S = 2.0

ProgressFn = Callable[["RigProgress"], None]


class RigError(ValueError):
    """A rig run that cannot start (bad configuration list, duration or truth; the message says which)."""


class ExcitationAborted(RigError):
    """The displacement left the safe band: the excitation was stopped and the rig put in its safe state."""

    def __init__(self, configuration: str, sample: int, time_s: float, displacement_m: float, limit_m: float, record: int | None = None):
        self.configuration = configuration
        self.sample = sample
        self.time_s = time_s
        self.displacement_m = displacement_m
        self.limit_m = limit_m
        self.record = record
        where = f"record {record}, configuration {configuration}" if record else f"configuration {configuration}"
        super().__init__(
            f"{where}: foot displacement {displacement_m * 1000:.1f} mm at t = {time_s:.3f} s (sample {sample + 1}) "
            f"is beyond the safe limit of {limit_m * 1000:.0f} mm; the excitation was stopped and the rig put in its safe state"
        )


@dataclass(frozen=True)
class RigProgress:
    """Where a run is: record ``record`` of ``records``, its configuration, the stage and how far it is.

    ``stage`` is ``"exciting"`` (``fraction`` of the record's samples taken;
    ``live`` holds the newest samples, decimated) or ``"fitting"`` (``fraction``
    of the pooled fit's outer iterations), then ``"done"`` after the last fit.
    """

    record: int
    records: int
    configuration: str
    stage: str
    fraction: float
    live: dict | None = None
    suggestion: str | None = None

    @property
    def overall(self) -> float:
        """Share of the whole run done (an excitation and its fit weigh the same)."""
        if self.stage == "done":
            return 1.0
        within = 0.5 * self.fraction if self.stage == "exciting" else 0.5 + 0.5 * self.fraction
        return min(1.0, ((self.record - 1) + within) / self.records)

    def to_dict(self) -> dict:
        out = {
            "record": self.record,
            "records": self.records,
            "configuration": self.configuration,
            "stage": self.stage,
            "fraction": round(float(self.fraction), 4),
            "overall": round(self.overall, 4),
        }
        if self.live is not None:
            out["live"] = self.live
        if self.suggestion is not None:
            out["suggestion"] = self.suggestion
        return out


@dataclass(frozen=True)
class RigRunResult:
    """A finished run: its records, the designed excitations, the last pooled fit and each step's suggestion."""

    records: tuple[Record, ...]
    result: IdentificationResult
    designs: tuple[dict, ...]
    suggestions: tuple[dict, ...] = field(default=())
    truth: LegParameters | None = None

    @property
    def configurations(self) -> list[str]:
        return [r.configuration.label for r in self.records]

    def to_dict(self) -> dict:
        """The run's protocol (JSON-ready): configurations, designs, suggestions, and the truth of the simulated leg."""
        return {
            "rig": "simulated",
            "configurations": self.configurations,
            "designs": list(self.designs),
            "suggestions": list(self.suggestions),
            "truth": None if self.truth is None else self.truth.as_dict(),
        }


def parameters_from_dict(values: dict) -> LegParameters:
    """A truth ``{"K1": ..., ..., "J3": ...}`` (all nine, positive and finite) as :class:`LegParameters`.

    Raises
    ------
    RigError
        If a parameter is missing, unknown, or not a positive finite number.

    Examples
    --------
    >>> parameters_from_dict(TABLE3_NOMINAL.as_dict()) == TABLE3_NOMINAL
    True
    >>> parameters_from_dict({"K1": 1.0})
    Traceback (most recent call last):
    ...
    backend.identification.rig.RigError: truth: missing K2, K3, C1, C2, C3, J1, J2, J3
    """
    unknown = sorted(set(values) - set(PARAMETER_NAMES))
    if unknown:
        raise RigError(f"truth: unknown parameter(s) {', '.join(unknown)} (expected {', '.join(PARAMETER_NAMES)})")
    missing = [n for n in PARAMETER_NAMES if n not in values]
    if missing:
        raise RigError(f"truth: missing {', '.join(missing)}")
    vector = []
    for name in PARAMETER_NAMES:
        v = values[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise RigError(f"truth: {name} must be a positive number, got {v!r}")
        vector.append(float(v))
    return LegParameters.from_vector(vector)


def run_configuration(
    truth: LegParameters,
    subject: Subject,
    configuration: Configuration | str,
    force_N: np.ndarray,
    *,
    period_s: float = 1e-3,
    limit_m: float = SAFE_DISPLACEMENT_LIMIT_M,
    seed: int = 0,
    displacement_noise_std_m: float = 5.0e-5,
    force_noise_std_N: float = 0.5,
    record_index: int | None = None,
    on_samples: Callable[[float, dict], None] | None = None,
) -> Record:
    """Excite the simulated leg in one configuration with ``force_N`` and record it.

    Each sample: the force is applied, the foot displacement and the force are
    measured (the displacement of the state at that instant, so the record
    follows eq. 14's ``y(k) = C x(k)`` with ``u(k)`` held over the next
    period), the guard checks the displacement, then the leg advances one
    period.

    Parameters
    ----------
    truth
        The simulated patient's K, C, J.
    subject
        Lengths and masses of the simulated leg (the same the fit uses).
    configuration
        Table 1's ``"1"``..``"4"`` or ``custom:th1,th2,th3``.
    force_N
        The actuator's force, one value per sample (N, positive up).
    period_s
        Sampling period (1 kHz by default).
    limit_m
        Safe displacement limit of the guard.
    seed
        Seed of the sensor noise.
    record_index
        1-based record number, for the abort message.
    on_samples
        ``on_samples(fraction, live)`` every :data:`PROGRESS_EVERY_S` of
        simulated time; ``live`` holds the new samples (every
        :data:`LIVE_DECIMATION`-th) as lists ``t_s``, ``force_N``, ``displacement_m``.

    Returns
    -------
    Record
        The measured force and displacement (with sensor noise).

    Raises
    ------
    ExcitationAborted
        At the first measured displacement beyond ``limit_m`` (the simulator is
        left in its safe state: no force).
    RigError
        If the force is empty or not finite, or the period not positive.

    Examples
    --------
    >>> from backend.identification.subject import TABLE2_SUBJECT
    >>> rec = run_configuration(TABLE3_NOMINAL, TABLE2_SUBJECT, "2", np.full(300, 20.0))
    >>> rec.n_samples, rec.configuration.label, bool(rec.displacement_m[-1] > 0)
    (300, '2', True)
    """
    config = configuration if isinstance(configuration, Configuration) else parse_configuration(configuration)
    force = np.asarray(force_N, dtype=float)
    if force.ndim != 1 or force.size == 0 or not np.all(np.isfinite(force)):
        raise RigError("force_N must be a non-empty 1-D array of finite numbers")
    if not (math.isfinite(period_s) and period_s > 0):
        raise RigError(f"period_s must be a positive number, got {period_s!r}")
    sim = Leg3DofSimulator(
        Leg3DofConfig(
            geometry=subject.geometry,
            params=truth,
            pose_rad=tuple(float(a) for a in config.angles_rad),
            displacement_noise_std_m=displacement_noise_std_m,
            force_noise_std_N=force_noise_std_N,
            max_step_s=period_s,
            seed=seed,
        )
    )
    guard = DisplacementGuard(limit_m)
    n = force.size
    measured_d = np.empty(n)
    measured_f = np.empty(n)
    every = max(1, int(round(PROGRESS_EVERY_S / period_s)))
    last_report = 0
    for k in range(n):
        sim.apply(float(force[k]))
        d, f, _ = sim.measure()
        if not guard.check(d):
            sim.apply(None)  # safe state first, then say why
            raise ExcitationAborted(config.label, k, k * period_s, d, limit_m, record=record_index)
        measured_d[k] = d
        measured_f[k] = f
        sim.advance(period_s)
        if on_samples is not None and (k + 1 - last_report >= every or k == n - 1):
            sl = slice(last_report, k + 1, LIVE_DECIMATION)
            on_samples((k + 1) / n, {
                "t_s": [round(i * period_s, 6) for i in range(last_report, k + 1, LIVE_DECIMATION)],
                "force_N": [round(float(v), 3) for v in measured_f[sl]],
                "displacement_m": [round(float(v), 7) for v in measured_d[sl]],
            })
            last_report = k + 1
    sim.apply(None)
    t = np.arange(n) * period_s
    return Record(config, t, measured_f, measured_d, source=f"simulated rig, configuration {config.label}")


def _check_plan(configurations: Sequence[str] | None, n_records: int, duration_s: float, sample_rate_hz: float) -> list[Configuration] | None:
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise RigError(f"sample_rate_hz must be a positive number, got {sample_rate_hz!r}")
    if not (math.isfinite(duration_s) and duration_s >= MIN_DURATION_S):
        raise RigError(f"duration_s must be at least {MIN_DURATION_S:g} s (the paper records 20 s), got {duration_s!r}")
    if configurations is None:
        if n_records < 1:
            raise RigError("n_records must be at least 1")
        return None
    if len(configurations) == 0:
        raise RigError("configurations: give at least one (or none at all to follow the suggestions)")
    try:
        return [parse_configuration(c) for c in configurations]
    except ValueError as exc:
        raise RigError(f"configurations: {exc}") from None


def suggest_after(result: IdentificationResult, subject: Subject, records: Sequence[Record], **design) -> dict:
    """The configuration to record next after ``result`` (``suggest_next_configuration``'s answer as a dict).

    Without a finite covariance to plan from (or a design that cannot be
    made), the Table 1 configuration recorded least so far, with ``fallback``
    saying why. ``design``: the keyword arguments of the comparison's designs.
    """
    why = "the last fit has no finite covariance (records too short?)"
    if np.all(np.isfinite(result.covariance_log)):
        try:
            return suggest_next_configuration(result, subject, **design).to_dict()
        except ProtocolError as exc:  # a band the short record cannot hold
            why = f"no record could be designed for the comparison ({exc})"
    # Nothing to plan from: take the Table 1 configuration recorded least so
    # far (first in order), so a short run still visits every pose.
    counts = {label: 0 for label in ("1", "2", "3", "4")}
    for rec in records:
        if rec.configuration.label in counts:
            counts[rec.configuration.label] += 1
    label = min(counts, key=lambda c: (counts[c], c))
    return {"configuration": label, "predicted_worst_rel_std": None, "worst_parameter": None, "candidates": {},
            "fallback": f"{why}: the configuration recorded least"}


def run_identification(
    truth: LegParameters,
    subject: Subject,
    *,
    configurations: Sequence[str] | None = None,
    n_records: int = DEFAULT_RECORDS,
    first: str = DEFAULT_FIRST_CONFIGURATION,
    duration_s: float = 20.0,
    sample_rate_hz: float = 1000.0,
    amplitude_m: float = 0.01,
    limit_m: float = SAFE_DISPLACEMENT_LIMIT_M,
    seed: int = 0,
    progress: ProgressFn | None = None,
) -> RigRunResult:
    """The whole protocol on the simulated rig: excite, record, fit (pooled), suggest; per configuration.

    Parameters
    ----------
    truth
        The simulated patient's true K, C, J.
    subject
        The known geometry and masses and the inertia prior (also the simulated leg's geometry).
    configurations
        The configurations in order; ``None``: start at ``first`` and follow
        :func:`~backend.identification.protocol.suggest_next_configuration`
        for ``n_records`` records (a configuration may come back when it is
        still the most informative).
    duration_s, sample_rate_hz
        Each record's length and rate (the paper: 20 s; 1 kHz).
    amplitude_m
        Peak displacement the designed force aims at (the paper's 1 cm).
    limit_m
        The guard's safe limit.
    seed
        Seed of the excitations and the sensor noise (record ``k`` uses ``seed + k``).
    progress
        Called with a :class:`RigProgress` as the run goes.

    Returns
    -------
    RigRunResult

    Raises
    ------
    ExcitationAborted
        When a record's displacement leaves the safe band.
    RigError
        On a bad plan (configurations, duration, rate).
    """
    plan = _check_plan(configurations, n_records, duration_s, sample_rate_hz)
    total = len(plan) if plan is not None else n_records
    report = progress or (lambda p: None)
    period_s = 1.0 / sample_rate_hz
    records: list[Record] = []
    designs: list[dict] = []
    suggestions: list[dict] = []
    result: IdentificationResult | None = None
    next_label = first
    for k in range(1, total + 1):
        config = plan[k - 1] if plan is not None else parse_configuration(next_label)
        # The first record is designed at the nominal parameters, the next ones
        # at the last fit, weighted by what it still leaves uncertain.
        estimate = TABLE3_NOMINAL if result is None else result.values_as_parameters()
        rel_std = None if result is None else [p.rel_std for p in result.parameters.values()]
        design = design_excitation(
            estimate, subject, config, rel_std=rel_std, amplitude_m=amplitude_m, limit_m=limit_m,
            duration_s=duration_s, sample_rate_hz=sample_rate_hz, seed=seed + k,
            # a record of T s holds nothing below 1/T Hz (its first frequency bin)
            frequency_range_hz=(max(0.05, 1.0 / duration_s), 50.0),
        )
        designs.append(design.to_dict())
        report(RigProgress(k, total, config.label, "exciting", 0.0))
        record = run_configuration(
            truth, subject, config, design.force_N, period_s=period_s, limit_m=limit_m, seed=seed + 1000 + k,
            record_index=k,
            on_samples=lambda fraction, live, k=k, label=config.label: report(RigProgress(k, total, label, "exciting", fraction, live)),
        )
        records.append(record)
        report(RigProgress(k, total, config.label, "fitting", 0.0))
        # Each fit starts where an upload's does (not at the last estimate: a
        # short first record can leave that far off, and the pooled data decide).
        try:
            result = fit_pooled(
                records, subject,
                progress=lambda stage, fraction, k=k, label=config.label: report(RigProgress(k, total, label, "fitting", fraction)),
            )
        except (IdentificationError, np.linalg.LinAlgError) as exc:
            raise RigError(f"record {k}, configuration {config.label}: the pooled fit failed ({exc})") from None
        # Suggested after every fit, the last one too: it is what to record next visit.
        suggestion = suggest_after(result, subject, records, amplitude_m=amplitude_m, duration_s=duration_s,
                              sample_rate_hz=sample_rate_hz, seed=seed)
        suggestions.append({"after_record": k, **suggestion})
        next_label = suggestion["configuration"]
    last = suggestions[-1]["configuration"] if suggestions else None
    report(RigProgress(total, total, records[-1].configuration.label, "done", 1.0, suggestion=last))
    return RigRunResult(tuple(records), result, tuple(designs), tuple(suggestions), truth)
