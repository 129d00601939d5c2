"""HTTP API of the stability regions (for the UI): ``/api/stability/...``.

Include it in the app with::

    from backend.stability.views import router as stability_router
    app.include_router(stability_router)

Endpoints (all values SI, names as in the CLI: ``overrides`` uses
``m c k tau Kp Kd mf cf kf T Mad``):

``GET  /api/stability/rigs``         the rig profile names
``POST /api/stability/map``          spectral radius on a (K_ad, C_ad) grid, boundary
                                     curves, and the robust stable mask
``POST /api/stability/check``        :func:`backend.stability.enforcement.check_gains`
``POST /api/stability/root-locus``   closed-loop poles as K_ad sweeps at one C_ad

Views are thin: validation is pydantic's (NaN, infinities, negative masses
and grids over 10^6 points are 422 before any computation), computation is
in :mod:`backend.stability.regions` and :mod:`backend.stability.enforcement`.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.auth.dependencies import require_role
from backend.compute import JobError, run_for_request
from backend.stability.admittance_loop import RigParameters, _stacked_roots
from backend.stability.enforcement import check_gains
from backend.stability.regions import (
    boundary_curves,
    characteristic_coefficients,
    rig_parameters,
    robust_parameter_sets,
    robust_stable_mask,
    short_parameters,
    spectral_radius_map,
)
from backend.user.models import ROLES
from hardware.profiles import available_rig_profiles, load_rig_profile

__all__ = [
    "router",
    "MAX_GRID_POINTS",
    "Overrides",
    "Axis",
    "Leg",
    "MapRequest",
    "CheckRequest",
    "RootLocusRequest",
]

#: Largest (K_ad, C_ad) grid a map request may ask for.
MAX_GRID_POINTS = 1_000_000
#: Longest root-locus sweep.
MAX_LOCUS_POINTS = 20_000
#: Most C_ad rows of a map (each gets its own boundary sweep).
MAX_MAP_ROWS = 20_000
# Points of the boundary sweeps of one map, all rows together.
_BOUNDARY_POINTS = 2_000_000
# Half-stroke of the seed-002 cylinder; the exact check is in the analysis.
_HALF_STROKE_M = 0.125

# For anyone logged in: the analyses show no patient data.
router = APIRouter(prefix="/api/stability", tags=["stability"], dependencies=[Depends(require_role(*ROLES))])

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)


class Overrides(BaseModel):
    """Parameter overrides by short name (SI units); ``k`` replaces the stiffness from pressures."""

    model_config = _STRICT

    m: float | None = Field(default=None, gt=0, le=1e3, description="moving mass [kg]")
    c: float | None = Field(default=None, ge=0, le=1e6, description="actuator viscous damping [N s/m]")
    k: float | None = Field(default=None, ge=0, le=1e8, description="actuator stiffness [N/m]")
    tau: float | None = Field(default=None, gt=0, le=100, description="valve/chamber lag [s]")
    Kp: float | None = Field(default=None, ge=0, le=1e9, description="inner P gain [N/m]")
    Kd: float | None = Field(default=None, ge=0, le=1e8, description="inner D gain [N s/m]")
    mf: float | None = Field(default=None, ge=0, le=1e3, description="leg mass [kg]")
    cf: float | None = Field(default=None, ge=0, le=1e6, description="leg damping [N s/m]")
    kf: float | None = Field(default=None, ge=0, le=1e8, description="leg stiffness [N/m]")
    T: float | None = Field(default=None, gt=0, le=10, description="control period [s]")
    Mad: float | None = Field(default=None, ge=0, le=1e4, description="admittance inertia [kg]")

    def given(self) -> dict[str, float]:
        """The overrides that were set."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class Axis(BaseModel):
    """``n`` grid values from ``lo`` to ``hi``."""

    model_config = _STRICT

    lo: float = Field(ge=0, le=1e9)
    hi: float = Field(gt=0, le=1e9)
    n: int = Field(ge=2, le=MAX_GRID_POINTS)

    @model_validator(mode="after")
    def _ordered(self) -> "Axis":
        if self.hi <= self.lo:
            raise ValueError("hi must be greater than lo")
        return self


class Leg(BaseModel):
    """Leg impedance ``m_f s^2 + c_f s + k_f`` (or its standard errors)."""

    model_config = _STRICT

    mass_kg: float = Field(ge=0, le=500)
    damping_N_s_per_m: float = Field(ge=0, le=1e6)
    stiffness_N_per_m: float = Field(ge=0, le=1e8)


class _RigRequest(BaseModel):
    model_config = _STRICT

    rig: str = Field(default="seed-002", min_length=1, max_length=64)
    overrides: Overrides = Overrides()


class _RobustMixin(BaseModel):
    leg: Leg | None = None
    leg_std: Leg | None = None
    stroke_range_m: tuple[float, float] | None = Field(default=None, description="planned piston range [m]")
    max_spectral_radius: float = Field(default=0.98, gt=0, le=1)

    @model_validator(mode="after")
    def _stroke_inside(self) -> "_RobustMixin":
        if self.stroke_range_m is not None:
            lo, hi = self.stroke_range_m
            if not (-_HALF_STROKE_M <= lo <= hi <= _HALF_STROKE_M):
                raise ValueError(f"stroke_range_m must be [lo, hi] with -{_HALF_STROKE_M} <= lo <= hi <= {_HALF_STROKE_M} m")
        return self


class MapRequest(_RigRequest, _RobustMixin):
    """A (K_ad, C_ad) map: K_ad log spaced (``lo > 0``), C_ad linear."""

    kad: Axis
    cad: Axis

    @model_validator(mode="after")
    def _size(self) -> "MapRequest":
        points = self.kad.n * self.cad.n
        if points > MAX_GRID_POINTS:
            raise ValueError(
                f"grid of {self.kad.n} x {self.cad.n} = {points} points is larger than the limit of "
                f"{MAX_GRID_POINTS}; use fewer points"
            )
        if self.kad.lo <= 0:
            raise ValueError("kad.lo must be > 0 (the K_ad axis is logarithmic)")
        if self.cad.n > MAX_MAP_ROWS:
            raise ValueError(f"cad.n = {self.cad.n} is more than the limit of {MAX_MAP_ROWS} rows")
        return self


class CheckRequest(_RigRequest, _RobustMixin):
    """Gains to check against the robust region."""

    K_ad_N_per_m: float = Field(ge=0, le=1e7)
    C_ad_N_s_per_m: float = Field(ge=0, le=1e6)
    M_ad_kg: float = Field(default=0.0, ge=0, le=1e4)

    @model_validator(mode="after")
    def _not_all_zero(self) -> "CheckRequest":
        if self.K_ad_N_per_m == 0 and self.C_ad_N_s_per_m == 0 and self.M_ad_kg == 0:
            raise ValueError("at least one of K_ad, C_ad, M_ad must be positive")
        return self


class RootLocusRequest(_RigRequest):
    """Poles of the closed loop at one C_ad while K_ad sweeps a log range."""

    cad: float = Field(ge=0, le=1e6)
    kad: Axis

    @model_validator(mode="after")
    def _size(self) -> "RootLocusRequest":
        if self.kad.n > MAX_LOCUS_POINTS:
            raise ValueError(f"root locus of {self.kad.n} points is longer than the limit of {MAX_LOCUS_POINTS}")
        if self.kad.lo <= 0:
            raise ValueError("kad.lo must be > 0 (the sweep is logarithmic)")
        return self


def _json(payload: dict[str, Any]) -> str:
    # json.dumps of plain lists is several times faster than FastAPI's
    # jsonable_encoder walk over 10^5 floats (and it runs in the worker).
    return json.dumps(payload, allow_nan=False)


# Jobs raise JobError(status, message) in the worker; run_for_request maps it.
_JobError = JobError


async def _run(request: Request, job, req) -> Any:
    """``job(req)`` in the compute pool (off the web process: it streams live data)."""
    return await run_for_request(request, job, req)


def _params(req: _RigRequest) -> tuple[RigParameters, dict[str, Any]]:
    try:
        profile = load_rig_profile(req.rig)
    except ValueError as exc:
        raise _JobError(422, str(exc)) from None
    except FileNotFoundError as exc:
        raise _JobError(404, str(exc)) from None
    try:
        return rig_parameters(profile, req.overrides.given()), profile
    except ValueError as exc:
        raise _JobError(422, str(exc)) from None


def _leg(leg: Leg | None) -> dict[str, float] | None:
    return None if leg is None else leg.model_dump()


@router.get("/rigs")
def list_rigs() -> dict[str, list[str]]:
    """Names of the rig profiles that can be analysed."""
    return {"rigs": available_rig_profiles()}


@router.post("/map")
async def stability_map(req: MapRequest, request: Request) -> Response:
    """Spectral radius grid, boundary curves per C_ad row and the robust stable mask.

    ``spectral_radius[i][j]`` is at ``cad[i]``, ``kad[j]``; so is
    ``robust_stable[i][j]`` (stable with ``max_spectral_radius`` for every
    stroke stiffness and leg corner). ``boundaries[i]`` lists the K_ad
    crossings of the unit circle at ``cad[i]`` for the nominal parameters.
    """
    return Response(await _run(request, _map_job, req), media_type="application/json")


def _map_job(req: MapRequest) -> str:
    params, _ = _params(req)
    kad = np.geomspace(req.kad.lo, req.kad.hi, req.kad.n)
    cad = np.linspace(req.cad.lo, req.cad.hi, req.cad.n)
    fixed_k = req.overrides.k is not None
    try:
        rho = spectral_radius_map(params, kad[None, :], cad[:, None])
        # As fine as the map (at least 400 points), within a bound on the total work.
        n_grid = min(max(400, req.kad.n), max(50, _BOUNDARY_POINTS // req.cad.n))
        curves = boundary_curves(
            params, cad, K_ad_min_N_per_m=req.kad.lo, K_ad_max_N_per_m=req.kad.hi, n_grid=n_grid
        )
        sets = robust_parameter_sets(
            params, leg=_leg(req.leg), leg_std=_leg(req.leg_std), stroke_range_m=req.stroke_range_m, stiffness_fixed=fixed_k
        )
        robust = robust_stable_mask(sets, kad[None, :], cad[:, None], max_spectral_radius=req.max_spectral_radius)
    except ValueError as exc:
        raise _JobError(422, str(exc)) from None
    ks = sorted({p.actuator_stiffness_N_per_m for p in sets})
    return _json(
        {
            "rig": req.rig,
            "params": short_parameters(params),
            "kad": kad.tolist(),
            "cad": cad.tolist(),
            "spectral_radius": np.round(rho, 6).tolist(),
            "boundaries": [
                {
                    "cad": float(c),
                    "crossings": [
                        {"kad": b.K_ad_N_per_m, "pole_kind": b.pole_kind, "becomes_stable": b.becomes_stable}
                        for b in row
                    ],
                }
                for c, row in zip(cad, curves)
            ],
            "robust": {
                "stable": robust.tolist(),
                "max_spectral_radius": req.max_spectral_radius,
                "n_cases": len(sets),
                "stiffness_range_N_per_m": [ks[0], ks[-1]],
            },
        }
    )


@router.post("/check")
async def check(req: CheckRequest, request: Request) -> dict[str, Any]:
    """Is this gain setting stable with margin for the patient and stroke? Why not, and what is?"""
    return await _run(request, _check_job, req)


def _check_job(req: CheckRequest) -> dict[str, Any]:
    params, _ = _params(req)
    try:
        result = check_gains(
            rig=params,
            leg=_leg(req.leg),
            leg_std=_leg(req.leg_std),
            stroke_range_m=req.stroke_range_m,
            K_ad=req.K_ad_N_per_m,
            C_ad=req.C_ad_N_s_per_m,
            M_ad=req.M_ad_kg,
            max_spectral_radius=req.max_spectral_radius,
            stiffness_fixed=req.overrides.k is not None,
        )
    except ValueError as exc:
        raise _JobError(422, str(exc)) from None
    return result.as_dict()


@router.post("/root-locus")
async def root_locus(req: RootLocusRequest, request: Request) -> Response:
    """Closed-loop poles (``[re, im]`` pairs) at each K_ad of a log sweep, at one C_ad.

    With ``M_ad = 0`` the characteristic polynomial has a root at 0 for every
    gain; it is left out.
    """
    return Response(await _run(request, _root_locus_job, req), media_type="application/json")


def _root_locus_job(req: RootLocusRequest) -> str:
    params, _ = _params(req)
    kad = np.geomspace(req.kad.lo, req.kad.hi, req.kad.n)
    try:
        coeffs, _ = characteristic_coefficients(params, kad, req.cad)
        poles = _stacked_roots(coeffs.T)
        crossings = boundary_curves(
            params, req.cad, K_ad_min_N_per_m=req.kad.lo, K_ad_max_N_per_m=req.kad.hi, n_grid=max(400, req.kad.n)
        )[0]
    except ValueError as exc:
        raise _JobError(422, str(exc)) from None
    order = np.argsort(-np.abs(poles), axis=1, kind="stable")  # dominant pole first
    poles = np.take_along_axis(poles, order, axis=1)
    return _json(
        {
            "rig": req.rig,
            "params": short_parameters(params),
            "cad": req.cad,
            "kad": kad.tolist(),
            "poles": np.round(np.stack([poles.real, poles.imag], axis=-1), 9).tolist(),
            "spectral_radius": np.abs(poles[:, 0]).tolist(),
            "crossings": [
                {"kad": b.K_ad_N_per_m, "pole_kind": b.pole_kind, "becomes_stable": b.becomes_stable} for b in crossings
            ],
        }
    )
