"""Identification records: a configuration and the sampled force and foot displacement.

CSV format (the CLI's ``--data N=file.csv``): a header with the columns
``t_s,force_N,displacement_m`` (any order, extra columns ignored), then one
row per sample.  Force and displacement are vertical, positive upward; the
displacement is measured from the configuration's equilibrium and the force is
the deviation from any static preload.  Rows are validated: a missing column,
a non-number or NaN, time not strictly increasing, uneven sampling, or a
displacement beyond the safe limit is rejected with the row named (row 1 is
the first data row, on line 2 of the file).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hardware.plants.leg3dof import TABLE1_CONFIGURATIONS_DEG

__all__ = [
    "RecordError",
    "Configuration",
    "Record",
    "parse_configuration",
    "read_record_csv",
    "record_to_csv",
    "validate_record",
    "SAFE_DISPLACEMENT_LIMIT_M",
    "MIN_SAMPLES",
    "COLUMNS",
]

#: Largest foot displacement accepted in a record: the paper excites to 1 cm
#: (its linearity bound) and saw at most 1.5 cm on subject 1; 2 cm leaves room
#: for that and refuses anything beyond.
SAFE_DISPLACEMENT_LIMIT_M = 0.02
#: Fewest samples a record may have (0.2 s at 1 kHz).
MIN_SAMPLES = 200
#: Allowed deviation of any sampling interval from the median one.
SAMPLING_TOLERANCE = 0.01
COLUMNS = ("t_s", "force_N", "displacement_m")


class RecordError(ValueError):
    """A bad record (the message names the row or the field)."""


@dataclass(frozen=True)
class Configuration:
    """A leg pose: a Table 1 configuration (``label`` "1".."4") or a custom one."""

    label: str
    angles_deg: tuple[float, float, float]

    @property
    def angles_rad(self) -> np.ndarray:
        return np.radians(np.array(self.angles_deg))

    @property
    def table1_index(self) -> int | None:
        return int(self.label) if self.label in {"1", "2", "3", "4"} else None

    def to_dict(self) -> dict:
        return {"label": self.label, "angles_deg": list(self.angles_deg)}


def parse_configuration(text: str | int) -> Configuration:
    """``"1"``..``"4"`` (Table 1) or ``"custom:th1,th2,th3"`` in degrees.

    Raises
    ------
    RecordError
        If the text is neither.

    Examples
    --------
    >>> parse_configuration("3").angles_deg
    (100.0, 5.0, -110.0)
    >>> parse_configuration("custom:95,20,-95").label
    'custom:95,20,-95'
    """
    raw = str(text).strip()
    if raw in {"1", "2", "3", "4"}:
        return Configuration(raw, tuple(float(v) for v in TABLE1_CONFIGURATIONS_DEG[int(raw)]))
    if raw.startswith("custom:"):
        parts = raw[len("custom:"):].split(",")
        try:
            angles = tuple(float(p) for p in parts)
        except ValueError:
            angles = ()
        if len(angles) != 3 or not all(math.isfinite(a) for a in angles):
            raise RecordError(f"configuration {raw!r}: custom needs three angles in degrees, e.g. custom:95,20,-95")
        if not (0.0 < angles[0] < 180.0):
            raise RecordError(f"configuration {raw!r}: theta1 must be within (0, 180) degrees (the leg below the hip)")
        return Configuration(raw, angles)
    raise RecordError(f"configuration {raw!r}: expected 1-4 (Table 1) or custom:th1,th2,th3 (degrees)")


@dataclass(frozen=True)
class Record:
    """One excitation: force in, foot displacement out, uniformly sampled."""

    configuration: Configuration
    t_s: np.ndarray
    force_N: np.ndarray
    displacement_m: np.ndarray
    source: str = ""

    @property
    def period_s(self) -> float:
        return float(np.median(np.diff(self.t_s)))

    @property
    def n_samples(self) -> int:
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) + self.period_s


def validate_record(
    t_s, force_N, displacement_m, *, safe_limit_m: float = SAFE_DISPLACEMENT_LIMIT_M, what: str = "record"
) -> None:
    """Check sampled arrays; raise :class:`RecordError` naming the first bad row (1-based).

    Examples
    --------
    >>> validate_record([0.0, 0.001, 0.001], [0, 0, 0], [0, 0, 0])
    Traceback (most recent call last):
    ...
    backend.identification.records.RecordError: record row 3: t_s 0.001 is not after the previous row's 0.001 (time must increase)
    """
    t = np.asarray(t_s, dtype=float)
    f = np.asarray(force_N, dtype=float)
    d = np.asarray(displacement_m, dtype=float)
    if not (t.shape == f.shape == d.shape) or t.ndim != 1:
        raise RecordError(f"{what}: t_s, force_N and displacement_m must be 1-D arrays of one length")
    for name, arr in (("t_s", t), ("force_N", f), ("displacement_m", d)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise RecordError(f"{what} row {bad[0] + 1}: {name} is {arr[bad[0]]} (need a finite number)")
    if t.size >= 2:
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            i = bad[0] + 1
            raise RecordError(f"{what} row {i + 1}: t_s {t[i]:g} is not after the previous row's {t[i - 1]:g} (time must increase)")
        step = float(np.median(dt))
        bad = np.flatnonzero(np.abs(dt - step) > SAMPLING_TOLERANCE * step)
        if bad.size:
            i = bad[0] + 1
            raise RecordError(
                f"{what} row {i + 1}: sampling interval {dt[i - 1]:g} s differs from the record's {step:g} s (need uniform sampling)"
            )
    over = np.flatnonzero(np.abs(d) > safe_limit_m)
    if over.size:
        i = over[0]
        raise RecordError(
            f"{what} row {i + 1}: displacement_m {d[i]:g} is beyond the safe limit of {safe_limit_m:g} m"
        )
    if t.size < MIN_SAMPLES:
        raise RecordError(f"{what}: {t.size} rows; need at least {MIN_SAMPLES}")


def read_record_csv(
    source: str | Path | io.TextIOBase,
    configuration: Configuration | str,
    *,
    safe_limit_m: float = SAFE_DISPLACEMENT_LIMIT_M,
) -> Record:
    """Read and validate one record's CSV (a path or an open text stream).

    Raises
    ------
    RecordError
        Missing columns, unreadable numbers, NaN, non-monotonic or uneven time,
        a displacement beyond ``safe_limit_m``, or too few rows; the message
        names the file and the row.
    """
    config = configuration if isinstance(configuration, Configuration) else parse_configuration(configuration)
    if isinstance(source, (str, Path)):
        name = str(source)
        try:
            stream = open(source, newline="", encoding="utf-8")
        except OSError as exc:
            raise RecordError(f"{name}: cannot read ({exc.strerror})") from None
    else:
        name, stream = getattr(source, "name", "record"), source
    with stream:
        reader = csv.reader(stream)
        header = next(reader, None)
        if header is None:
            raise RecordError(f"{name}: empty file (need the header {','.join(COLUMNS)})")
        header = [h.strip() for h in header]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise RecordError(f"{name}: missing column(s) {', '.join(missing)} (need {','.join(COLUMNS)})")
        index = [header.index(c) for c in COLUMNS]
        rows = []
        for row_no, row in enumerate(reader, start=1):
            if not row or all(not cell.strip() for cell in row):
                continue
            values = []
            for column, i in zip(COLUMNS, index):
                cell = row[i].strip() if i < len(row) else ""
                try:
                    values.append(float(cell))
                except ValueError:
                    raise RecordError(f"{name} row {row_no}: {column} {cell!r} is not a number") from None
            rows.append(values)
    data = np.array(rows, dtype=float).reshape(-1, 3)
    validate_record(data[:, 0], data[:, 1], data[:, 2], safe_limit_m=safe_limit_m, what=name)
    return Record(config, data[:, 0].copy(), data[:, 1].copy(), data[:, 2].copy(), source=name)


def record_to_csv(record: Record) -> str:
    """The record as CSV text in the format :func:`read_record_csv` reads."""
    out = io.StringIO()
    out.write(",".join(COLUMNS) + "\n")
    for t, f, d in zip(record.t_s, record.force_N, record.displacement_m):
        out.write(f"{t:.6f},{f:.6g},{d:.9g}\n")
    return out.getvalue()
