"""The /api/stability router on a tiny app of its own."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.testclient import TestClient

from backend.auth.dependencies import current_user
from backend.user.models import User

from backend.stability.views import router


@pytest.fixture(scope="module")
def client() -> TestClient:
    app = FastAPI()
    app.include_router(router)
    # The router needs a logged-in user; the access test covers that. Here: a therapist.
    app.dependency_overrides[current_user] = lambda: User(id=1, username="t", role="therapist", active=True)

    # As backend/app.py does: keep where and why, never echo the input (NaN is not JSON).
    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        detail = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")} for e in exc.errors()]
        return JSONResponse({"detail": detail}, status_code=422)

    return TestClient(app)


MAP = {"rig": "seed-002", "kad": {"lo": 100.0, "hi": 1e5, "n": 40}, "cad": {"lo": 0.0, "hi": 30.0, "n": 3}}
LEG = {"mass_kg": 18.1, "damping_N_s_per_m": 211.0, "stiffness_N_per_m": 1987.0}
LEG_STD = {"mass_kg": 2.0, "damping_N_s_per_m": 30.0, "stiffness_N_per_m": 300.0}


def test_rigs(client):
    r = client.get("/api/stability/rigs")
    assert r.status_code == 200 and "seed-002" in r.json()["rigs"]


def test_map(client):
    r = client.post("/api/stability/map", json={**MAP, "leg": LEG, "leg_std": LEG_STD, "stroke_range_m": [-0.05, 0.05]})
    assert r.status_code == 200, r.text
    body = r.json()
    rho = np.array(body["spectral_radius"])
    robust = np.array(body["robust"]["stable"])
    assert rho.shape == robust.shape == (3, 40)
    assert np.all(rho[robust] < 0.98) and robust.sum() < (rho < 0.98).sum()
    assert body["robust"]["n_cases"] == 45
    lo_k, hi_k = body["robust"]["stiffness_range_N_per_m"]
    assert lo_k == pytest.approx(10e3, rel=1e-3) and hi_k > lo_k
    row = body["boundaries"][1]  # C_ad = 15
    assert row["cad"] == 15.0
    assert [c["kad"] for c in row["crossings"]] == pytest.approx([969.0, 21265.0], rel=0.01)
    assert [c["pole_kind"] for c in row["crossings"]] == ["real", "complex"]


def test_map_with_stiffness_override_ignores_the_stroke(client):
    r = client.post("/api/stability/map", json={**MAP, "overrides": {"k": 33000.0}, "stroke_range_m": [-0.1, 0.1]})
    assert r.status_code == 200
    assert r.json()["robust"]["stiffness_range_N_per_m"] == [33000.0, 33000.0]
    assert r.json()["params"]["k"] == 33000.0


@pytest.mark.parametrize(
    "body, needle",
    [
        ('{"kad": {"lo": NaN, "hi": 1e5, "n": 10}, "cad": {"lo": 0, "hi": 30, "n": 3}}', "finite"),
        ('{"kad": {"lo": 100, "hi": Infinity, "n": 10}, "cad": {"lo": 0, "hi": 30, "n": 3}}', "finite"),
    ],
)
def test_nan_and_infinity_are_422(client, body, needle):
    r = client.post("/api/stability/map", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and needle in r.text


@pytest.mark.parametrize(
    "patch",
    [
        {"overrides": {"m": -1.0}},
        {"overrides": {"mf": -5.0}},
        {"overrides": {"tau": 0.0}},
        {"overrides": {"zeta": 1.0}},
        {"leg": {**LEG, "mass_kg": -1.0}},
        {"stroke_range_m": [-0.2, 0.0]},
        {"kad": {"lo": 0.0, "hi": 1e5, "n": 10}},
        {"kad": {"lo": 1e5, "hi": 100.0, "n": 10}},
        {"max_spectral_radius": 1.5},
        {"rig": "../../etc/passwd"},
    ],
)
def test_bad_map_requests_are_422(client, patch):
    r = client.post("/api/stability/map", json={**MAP, **patch})
    assert r.status_code == 422, r.text


def test_grid_over_a_million_points_is_a_fast_422(client):
    t0 = time.perf_counter()
    r = client.post("/api/stability/map", json={**MAP, "kad": {"lo": 100, "hi": 1e5, "n": 1001}, "cad": {"lo": 0, "hi": 30, "n": 1000}})
    assert r.status_code == 422 and "1000000" in r.text and "limit" in r.text
    assert time.perf_counter() - t0 < 1.0


def test_unknown_rig_is_404(client):
    assert client.post("/api/stability/map", json={**MAP, "rig": "no-such-rig"}).status_code == 404


def test_check(client):
    good = client.post("/api/stability/check", json={"K_ad_N_per_m": 5000, "C_ad_N_s_per_m": 15, "leg": LEG,
                                                     "leg_std": LEG_STD, "stroke_range_m": [-0.05, 0.05]})
    assert good.status_code == 200 and good.json()["ok"] is True
    bad = client.post("/api/stability/check", json={"K_ad_N_per_m": 500, "C_ad_N_s_per_m": 15})
    body = bad.json()
    assert bad.status_code == 200 and body["ok"] is False and "too soft" in body["reason"]
    assert set(body["nearest_stable"]) == {"K_ad_N_per_m", "C_ad_N_s_per_m"}
    for gains in ({"K_ad_N_per_m": 0, "C_ad_N_s_per_m": 0}, {"K_ad_N_per_m": -1, "C_ad_N_s_per_m": 15}):
        assert client.post("/api/stability/check", json=gains).status_code == 422


def test_root_locus(client):
    r = client.post("/api/stability/root-locus", json={"cad": 15.0, "kad": {"lo": 100.0, "hi": 2e5, "n": 300}})
    assert r.status_code == 200
    body = r.json()
    poles = np.array(body["poles"])
    assert poles.shape == (300, 5, 2)  # 5 poles (the trivial z = 0 of M_ad = 0 left out), [re, im]
    radius = np.array(body["spectral_radius"])
    np.testing.assert_allclose(radius, np.hypot(poles[:, 0, 0], poles[:, 0, 1]), rtol=1e-8)
    kad = np.array(body["kad"])
    assert np.all(radius[kad < 900] > 1) and np.all(radius[(kad > 1100) & (kad < 20000)] < 1)
    assert [c["kad"] for c in body["crossings"]] == pytest.approx([969.0, 21265.0], rel=0.01)
    # Below boundary 1 the dominant pole is on the negative real axis (Fig. 11).
    assert poles[0, 0, 0] < -1 and abs(poles[0, 0, 1]) < 1e-9
    too_long = client.post("/api/stability/root-locus", json={"cad": 15.0, "kad": {"lo": 100.0, "hi": 2e5, "n": 50000}})
    assert too_long.status_code == 422
