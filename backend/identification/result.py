"""Result dataclasses of an identification (pure data; ``to_dict``/``to_json`` for the CLI, API and storage)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from backend.identification.records import Configuration

__all__ = ["ParameterEstimate", "RecordFit", "EquivalentImpedance", "IdentificationResult", "UNITS"]

UNITS = {
    "K1": "N m/rad", "K2": "N m/rad", "K3": "N m/rad",
    "C1": "N m s/rad", "C2": "N m s/rad", "C3": "N m s/rad",
    "J1": "kg m^2", "J2": "kg m^2", "J3": "kg m^2",
    "M": "kg", "C": "N s/m", "K": "N/m",
}


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class ParameterEstimate:
    """One parameter: value, standard error (posterior, includes any prior), identifiability.

    ``data_rel_std`` is the relative standard error from the data alone (no
    prior); ``identifiable`` is ``data_rel_std <= threshold``, so a parameter
    that only the prior pins is reported as unidentifiable however narrow its
    posterior.
    """

    name: str
    value: float
    std: float
    rel_std: float
    data_rel_std: float
    identifiable: bool
    unit: str

    def interval(self, k: float = 2.0) -> tuple[float, float]:
        return self.value - k * self.std, self.value + k * self.std

    def covers(self, truth: float, k: float = 2.0) -> bool:
        lo, hi = self.interval(k)
        return lo <= truth <= hi

    def to_dict(self) -> dict:
        return {
            "value": self.value,
            "std": _finite(self.std),
            "rel_std": _finite(self.rel_std),
            "data_rel_std": _finite(self.data_rel_std),
            "identifiable": self.identifiable,
            "unit": self.unit,
        }


@dataclass(frozen=True)
class EquivalentImpedance:
    """Equivalent (m_f, c_f, k_f) at the foot in one configuration, with standard errors."""

    configuration: Configuration
    mass_kg: float
    damping_N_s_per_m: float
    stiffness_N_per_m: float
    mass_std_kg: float
    damping_std_N_s_per_m: float
    stiffness_std_N_per_m: float

    def to_dict(self) -> dict:
        return {
            "configuration": self.configuration.label,
            "mass_kg": self.mass_kg,
            "damping_N_s_per_m": self.damping_N_s_per_m,
            "stiffness_N_per_m": self.stiffness_N_per_m,
            "std": {
                "mass_kg": _finite(self.mass_std_kg),
                "damping_N_s_per_m": _finite(self.damping_std_N_s_per_m),
                "stiffness_N_per_m": _finite(self.stiffness_std_N_per_m),
            },
        }


@dataclass(frozen=True)
class RecordFit:
    """How the model fits one record; the traces are for plotting."""

    configuration: Configuration
    n_samples: int
    n_estimation: int
    rms_residual_m: float
    simulation_rms_m: float
    validation_rms_m: float | None
    noise_std_m: float
    t_s: np.ndarray = field(repr=False)
    measured_m: np.ndarray = field(repr=False)
    predicted_m: np.ndarray = field(repr=False)

    def to_dict(self, traces: bool = False, max_points: int = 2000) -> dict:
        out = {
            "configuration": self.configuration.to_dict(),
            "n_samples": self.n_samples,
            "n_estimation": self.n_estimation,
            "rms_residual_m": self.rms_residual_m,
            "simulation_rms_m": self.simulation_rms_m,
            "validation_rms_m": self.validation_rms_m,
            "noise_std_m": self.noise_std_m,
        }
        if traces:
            step = max(1, math.ceil(self.t_s.size / max_points))
            out["traces"] = {
                "t_s": self.t_s[::step].tolist(),
                "measured_m": self.measured_m[::step].tolist(),
                "predicted_m": self.predicted_m[::step].tolist(),
            }
        return out


@dataclass(frozen=True)
class IdentificationResult:
    """A fit: parameters with standard errors and flags, fit quality, equivalent foot impedance."""

    model: str
    parameters: dict[str, ParameterEstimate]
    records: tuple[RecordFit, ...]
    equivalent: tuple[EquivalentImpedance, ...]
    covariance_log: np.ndarray = field(repr=False)
    nonlinear: bool = True
    converged: bool = True
    iterations: int = 0
    threshold: float = 0.3
    prior: dict | None = None
    notes: tuple[str, ...] = ()

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters.values()])

    def values_as_parameters(self):
        """The estimate as :class:`~hardware.plants.leg3dof.LegParameters` (3-DOF results only)."""
        from hardware.plants.leg3dof import LegParameters

        return LegParameters.from_vector(self.values)

    @property
    def unidentifiable(self) -> list[str]:
        return [n for n, p in self.parameters.items() if not p.identifiable]

    @property
    def rms_residual_m(self) -> float:
        n = sum(r.n_estimation for r in self.records)
        return math.sqrt(sum(r.rms_residual_m**2 * r.n_estimation for r in self.records) / n)

    @property
    def validation_rms_m(self) -> float | None:
        held = [(r.validation_rms_m, r.n_samples - r.n_estimation) for r in self.records if r.validation_rms_m is not None]
        if not held:
            return None
        return math.sqrt(sum(v * v * n for v, n in held) / sum(n for _, n in held))

    def to_dict(self, traces: bool = False) -> dict:
        out = {
            "model": self.model,
            "parameters": {n: p.to_dict() for n, p in self.parameters.items()},
            "fit": {
                "rms_residual_m": self.rms_residual_m,
                "validation_rms_m": self.validation_rms_m,
                "records": [r.to_dict(traces=traces) for r in self.records],
            },
            "nonlinear": self.nonlinear,
            "converged": self.converged,
            "iterations": self.iterations,
            "unidentifiable_threshold_rel_std": self.threshold,
            "unidentifiable": self.unidentifiable,
            "prior": self.prior,
            "notes": list(self.notes),
        }
        if self.equivalent:
            first = self.equivalent[0].to_dict()
            out["equivalent"] = {k: first[k] for k in ("mass_kg", "damping_N_s_per_m", "stiffness_N_per_m")}
            out["equivalent"]["configuration"] = first["configuration"]
            out["equivalent"]["std"] = first["std"]
            out["equivalent_by_configuration"] = [e.to_dict() for e in self.equivalent]
        return out

    def to_json(self, traces: bool = False) -> str:
        return json.dumps(self.to_dict(traces=traces), allow_nan=False)
