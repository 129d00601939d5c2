"""Stability analysis of admittance-controlled rigs (seed 002: servo-pneumatic leg actuator).

See :mod:`backend.stability.admittance_loop` for the discrete closed loop,
:mod:`backend.stability.calibrate_seed_002` for the calibration that produced
``hardware/profiles/seed-002.json``, :mod:`backend.stability.regions` for
maps, boundary curves, robust regions and sensitivities,
:mod:`backend.stability.enforcement` for the gain check, and
:mod:`backend.stability.experiment` for the simulated step tests.
``backend.stability.cli`` is ``rehab stability``; ``backend.stability.views``
the ``/api/stability`` router (not imported here: it needs FastAPI).
"""

from backend.stability.admittance_loop import (
    RigParameters,
    StabilityBoundary,
    spectral_radius,
    spectral_radius_grid,
    stability_boundaries,
)
from backend.stability.enforcement import GainCheck, check_gains, planned_stroke_range_m
from backend.stability.regions import (
    LegImpedance,
    boundary_curves,
    rig_parameters,
    robust_parameter_sets,
    robust_stable_mask,
    sensitivity_table,
    spectral_radius_map,
)

__all__ = [
    "RigParameters",
    "StabilityBoundary",
    "spectral_radius",
    "spectral_radius_grid",
    "stability_boundaries",
    "GainCheck",
    "check_gains",
    "planned_stroke_range_m",
    "LegImpedance",
    "boundary_curves",
    "rig_parameters",
    "robust_parameter_sets",
    "robust_stable_mask",
    "sensitivity_table",
    "spectral_radius_map",
]
