"""The subject's known leg data (lengths, masses, CoM ratios) and the inertia prior.

``subject.json`` (the CLI's ``--subject``) holds ``thigh_length_m,
shank_length_m, foot_length_m, thigh_mass_kg, shank_mass_kg, foot_mass_kg``,
optionally ``thigh_com_ratio`` etc. (default 0.5), and optionally the
geometric inertia estimates ``thigh_inertia_kg_m2, shank_inertia_kg_m2,
foot_inertia_kg_m2`` (the paper's Table 8 SolidWorks values, about each CoM)
with ``inertia_prior_rel_std``.  Without them the prior's centre is Winter's
radius-of-gyration estimate (:func:`hardware.plants.leg3dof.geometric_inertia_estimate`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hardware.plants.leg3dof import (
    TABLE2_GEOMETRY,
    TABLE3_NOMINAL,
    LegGeometry,
    geometric_inertia_estimate,
)

__all__ = [
    "SubjectError",
    "InertiaPrior",
    "Subject",
    "subject_from_dict",
    "load_subject",
    "TABLE2_SUBJECT",
    "DEFAULT_PRIOR_REL_STD",
    "WINTER_PRIOR_REL_STD",
]

#: Width of the inertia prior when the subject gives geometric estimates: the
#: paper's Table 8 finds its SolidWorks estimates within 22 % of the identified
#: inertias, so a 30 % (log-scale) standard deviation covers that at 1.4 sigma.
DEFAULT_PRIOR_REL_STD = 0.30
#: Width when only Winter's radii of gyration are available: they differ from
#: Table 8's geometric estimates by up to 40 % (the foot), hence wider.
WINTER_PRIOR_REL_STD = 0.50

_REQUIRED = ("thigh_length_m", "shank_length_m", "foot_length_m", "thigh_mass_kg", "shank_mass_kg", "foot_mass_kg")
_OPTIONAL = ("thigh_com_ratio", "shank_com_ratio", "foot_com_ratio")
_INERTIA = ("thigh_inertia_kg_m2", "shank_inertia_kg_m2", "foot_inertia_kg_m2")


class SubjectError(ValueError):
    """Bad subject data (the message names the field)."""


@dataclass(frozen=True)
class InertiaPrior:
    """Gaussian prior on ``log J_i``: centre ``inertia_kg_m2``, standard deviation ``rel_std`` (relative)."""

    inertia_kg_m2: tuple[float, float, float]
    rel_std: float
    source: str

    def __post_init__(self) -> None:
        if len(self.inertia_kg_m2) != 3 or any(not (math.isfinite(v) and v > 0) for v in self.inertia_kg_m2):
            raise SubjectError("inertia prior: need three positive inertias")
        if not (math.isfinite(self.rel_std) and self.rel_std > 0):
            raise SubjectError("inertia prior: rel_std must be positive")


@dataclass(frozen=True)
class Subject:
    """A subject's leg: the known geometry and the inertia prior."""

    geometry: LegGeometry
    prior: InertiaPrior

    @classmethod
    def from_geometry(cls, geometry: LegGeometry, *, inertia_kg_m2=None, rel_std: float | None = None) -> "Subject":
        if inertia_kg_m2 is None:
            centre = tuple(float(v) for v in geometric_inertia_estimate(geometry))
            return cls(geometry, InertiaPrior(centre, rel_std or WINTER_PRIOR_REL_STD, "Winter 2009 radii of gyration"))
        centre = tuple(float(v) for v in inertia_kg_m2)
        return cls(geometry, InertiaPrior(centre, rel_std or DEFAULT_PRIOR_REL_STD, "geometric estimate given"))

    def to_dict(self) -> dict:
        g = self.geometry
        out = {f: getattr(g, f) for f in _REQUIRED + _OPTIONAL}
        out.update({k: v for k, v in zip(_INERTIA, self.prior.inertia_kg_m2)})
        out["inertia_prior_rel_std"] = self.prior.rel_std
        return out


#: The paper's simulation subject (Table 2) with Table 3's nominal inertias as
#: its geometric estimate.
TABLE2_SUBJECT = Subject.from_geometry(TABLE2_GEOMETRY, inertia_kg_m2=tuple(TABLE3_NOMINAL.inertia))


def _number(data: dict, key: str) -> float:
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SubjectError(f"subject: {key} must be a finite number, got {value!r}")
    return float(value)


def subject_from_dict(data: dict) -> Subject:
    """Validate a subject mapping and build the :class:`Subject`.

    Raises
    ------
    SubjectError
        Naming the missing, unknown or invalid field.

    Examples
    --------
    >>> s = subject_from_dict({"thigh_length_m": 0.45, "shank_length_m": 0.45, "foot_length_m": 0.15,
    ...                        "thigh_mass_kg": 10, "shank_mass_kg": 4, "foot_mass_kg": 1.5})
    >>> s.prior.source
    'Winter 2009 radii of gyration'
    """
    if not isinstance(data, dict):
        raise SubjectError("subject: expected a JSON object")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise SubjectError(f"subject: missing {', '.join(missing)}")
    unknown = sorted(set(data) - set(_REQUIRED) - set(_OPTIONAL) - set(_INERTIA) - {"inertia_prior_rel_std", "name"})
    if unknown:
        raise SubjectError(f"subject: unknown field(s) {', '.join(unknown)}")
    values = {k: _number(data, k) for k in _REQUIRED + _OPTIONAL if k in data}
    try:
        geometry = LegGeometry(**values)
    except ValueError as exc:
        raise SubjectError(f"subject: {exc}") from None
    given = [k for k in _INERTIA if k in data]
    if given and len(given) != 3:
        raise SubjectError(f"subject: give all of {', '.join(_INERTIA)} or none")
    inertia = [_number(data, k) for k in _INERTIA] if given else None
    if inertia is not None and any(v <= 0 for v in inertia):
        raise SubjectError("subject: inertias must be positive")
    rel_std = _number(data, "inertia_prior_rel_std") if "inertia_prior_rel_std" in data else None
    if rel_std is not None and rel_std <= 0:
        raise SubjectError("subject: inertia_prior_rel_std must be positive")
    return Subject.from_geometry(geometry, inertia_kg_m2=inertia, rel_std=rel_std)


def load_subject(path: str | Path) -> Subject:
    """Read ``subject.json``.

    Raises
    ------
    SubjectError
        If the file cannot be read or parsed, or a field is wrong.
    """
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise SubjectError(f"subject: cannot read {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise SubjectError(f"subject: {path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return subject_from_dict(data)


