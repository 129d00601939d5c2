"""Stability analysis of admittance-controlled rigs (seed 002: servo-pneumatic leg actuator).

See :mod:`backend.stability.admittance_loop` for the discrete closed loop and
:mod:`backend.stability.calibrate_seed_002` for the calibration that produced
``hardware/profiles/seed-002.json``.
"""

from backend.stability.admittance_loop import (
    RigParameters,
    StabilityBoundary,
    spectral_radius,
    spectral_radius_grid,
    stability_boundaries,
)

__all__ = [
    "RigParameters",
    "StabilityBoundary",
    "spectral_radius",
    "spectral_radius_grid",
    "stability_boundaries",
]
