"""The feasible (alpha, beta) set of eq. 36 per band, and the live assistance change checked by it (seed 000)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from pydantic import TypeAdapter, ValidationError

from backend.assist.admittance import TABLE2_PARAMS
from backend.assist.controller import check_schedule_gains, knee_design_params
from backend.assist.design import design
from backend.assist.feasible_set import (
    band_region,
    feasible_regions,
    inside_band,
    max_assist_scale,
    scaled_design_passes,
    scaled_gains,
    scaled_schedule,
)
from backend.assist.live import check_live_assist, current_assist, law_gains
from backend.patient.schemas import default_limits
from backend.session.kinds import KINDS
from backend.session.kinds.knee_exo import AssistRefused, apply_live_change, check_live_gains
from backend.session.knee_law import knee_law_spec
from backend.session.law import LawFault
from backend.session.schemas import GainsChange, KneeAssistChange, KneeAssistSettings, PneumaticGains, SessionCreate
from backend.session.errors import SessionError
from hardware.node.plant import make_plant

DELTA = 0.3
KNEE = knee_design_params()
CASES = {"table2": (TABLE2_PARAMS, 10.0), "knee": (KNEE, 10.0), "knee-wide": (KNEE, 30.0)}


@pytest.fixture(scope="module", params=list(CASES))
def designed(request):
    params, w_f = CASES[request.param]
    result = design(params, w_f, DELTA, exo=None)
    return params, w_f, result, feasible_regions(result)


def _about(region, factor):
    """The boundary's points moved towards (factor < 1) or away from (> 1) its mean, in gain units."""
    a, b = np.array(region.boundary_alpha), np.array(region.boundary_beta)
    ca, cb = a.mean(), b.mean()
    return ca + factor * (a - ca), cb + factor * (b - cb)


def test_the_designed_point_of_each_band_lies_inside_its_set_and_on_the_drawn_boundary(designed):
    params, _w_f, result, regions = designed
    assert [r.name for r in regions] == [b.name for b in result.bands]
    for band, region in zip(result.bands, regions):
        assert region.constraint_range_rad_s == band.constraint_range_rad_s
        assert inside_band(params, region.designed_alpha, region.designed_beta, region.constraint_range_rad_s, DELTA)
        # The optimum lies on the set's edge (more assistance would break a bound): a vertex of the polygon.
        a, b = np.array(region.boundary_alpha), np.array(region.boundary_beta)
        span_a, span_b = np.ptp(a), np.ptp(b)
        gap = np.hypot((a - band.alpha) / span_a, (b - band.beta) / span_b).min()
        assert gap < 1e-3, gap
        assert region.boundary_alpha and max(region.boundary_alpha) < region.alpha_max


def test_the_drawn_boundary_is_the_sets_own(designed):
    params, _w_f, _result, regions = designed
    for region in regions:
        rng = region.constraint_range_rad_s
        inner = [inside_band(params, x, y, rng, DELTA) for x, y in zip(*_about(region, 0.995))]
        outer = [inside_band(params, x, y, rng, DELTA) for x, y in zip(*_about(region, 1.02))]
        assert all(inner), f"{region.name}: {inner.count(False)} points just inside the boundary fail eq. 36"
        assert not any(outer), f"{region.name}: {sum(outer)} points just outside the boundary pass eq. 36"


def test_a_point_outside_the_set_is_detected(designed):
    params, _w_f, _result, regions = designed
    for region in regions:
        rng = region.constraint_range_rad_s
        beyond = scaled_gains(region.designed_alpha, region.designed_beta, 1.5)  # half as much again as the optimum
        assert not inside_band(params, *beyond, rng, DELTA)
        assert not inside_band(params, region.alpha_max + 1e-3, 0.0, rng, DELTA)  # K_a < 0
        assert inside_band(params, 1.0, 0.0, rng, DELTA)  # the unassisted point is always in


def test_the_schedule_path_runs_through_the_rule_inside_its_band(designed):
    _params, _w_f, result, regions = designed
    for band, region in zip(result.bands, regions):
        w = np.array(region.path_w_rad_s)
        inside = (w >= band.w_lo_rad_s) & (w <= band.w_hi_rad_s)
        a, b = result.schedule.evaluate(w)
        assert np.allclose(region.path_alpha, a) and np.allclose(region.path_beta, b)
        # Away from the transitions the schedule gives the rule itself.
        mid = 0.5 * (band.w_lo_rad_s + band.w_hi_rad_s)
        assert np.isclose(np.interp(mid, w, region.path_alpha), band.alpha) and inside.any()


def test_a_set_without_interior_is_refused():
    with pytest.raises(ValueError, match="no interior"):
        band_region(KNEE, (0.0, 10.0), 0.0)


def test_scaling_keeps_the_rules_inside_up_to_the_largest_feasible_scale(designed):
    params, w_f, result, _regions = designed
    fallback = (result.ofac.alpha, result.ofac.beta)
    s_max = max_assist_scale(params, result.schedule, fallback, DELTA, w_f)
    assert 0.9 <= s_max <= 1.05  # the design sits on the set's edge
    for s in (0.0, 0.5, s_max):
        assert scaled_design_passes(params, result.schedule, fallback, DELTA, w_f, s)
        assert check_schedule_gains(params, scaled_schedule(result.schedule, s), DELTA, w_f).ok
    assert not scaled_design_passes(params, result.schedule, fallback, DELTA, w_f, s_max + 0.01)


def test_a_live_change_inside_is_accepted_with_the_scaled_rules():
    v = check_live_assist(KNEE, 10.0, delta=DELTA, assist_scale=0.6)
    assert v.ok and v.nearest is None
    r = design(KNEE, 10.0, DELTA, exo=None)
    g = v.law_gains
    assert g["assist_scale"] == 0.6 and g["delta"] == DELTA
    assert g["rule_alpha"] == pytest.approx([1 + 0.6 * (a - 1) for a in r.schedule.alpha])
    assert g["rule_beta"] == pytest.approx([0.6 * b for b in r.schedule.beta])
    assert (g["fallback_alpha"], g["fallback_beta"]) == pytest.approx(scaled_gains(r.ofac.alpha, r.ofac.beta, 0.6))
    # A larger comfort bound is designed again and allows more assistance than the old one.
    wider = check_live_assist(KNEE, 10.0, delta=0.45, assist_scale=1.0)
    assert wider.ok and wider.law_gains["rule_alpha"][0] > r.schedule.alpha[0]


@pytest.mark.parametrize("scale, delta", [(1.5, DELTA), (2.0, 0.1), (1.2, 0.45)])
def test_a_live_change_outside_is_refused_with_a_nearest_setting_that_passes(scale, delta):
    v = check_live_assist(KNEE, 10.0, delta=delta, assist_scale=scale)
    assert not v.ok and v.law_gains is None and "leaves the feasible set" in v.reason
    nearest = v.nearest
    assert nearest["delta"] == delta and 0 < nearest["assist_scale"] < scale
    assert round(nearest["assist_scale"] * 100) == pytest.approx(nearest["assist_scale"] * 100)  # a 0.01 step
    again = check_live_assist(KNEE, 10.0, delta=nearest["delta"], assist_scale=nearest["assist_scale"])
    assert again.ok, again.reason
    assert not check_live_assist(KNEE, 10.0, delta=delta, assist_scale=nearest["assist_scale"] + 0.01).ok


def test_the_live_page_answer_has_the_sets_and_the_current_gains():
    out = current_assist(KNEE, 10.0, delta=DELTA, assist_scale=0.5)
    assert out["assist_scale"] == 0.5 and out["max_assist_scale"] == pytest.approx(1.0, abs=0.05)
    (region,) = out["feasible_sets"]
    assert region["current"]["alpha"] == pytest.approx(1 + 0.5 * (region["designed"]["alpha"] - 1))
    assert region["current"]["beta"] == pytest.approx(0.5 * region["designed"]["beta"])
    assert len(region["boundary"]["alpha"]) == len(region["boundary"]["beta"]) > 90


# -- the body of PATCH /api/sessions/{id}/gains -------------------------------------------

def test_the_gains_body_is_the_rigs_gains_or_a_knee_change():
    adapter = TypeAdapter(GainsChange)
    assert isinstance(adapter.validate_python({"K_ad_N_per_m": 1000.0, "C_ad_N_s_per_m": 15.0}), PneumaticGains)
    change = adapter.validate_python({"assist_scale": 0.8})
    assert isinstance(change, KneeAssistChange) and change.delta is None
    assert adapter.validate_python({"delta": 0.25, "assist_scale": 1.0}).delta == 0.25
    for bad in ({"assist_scale": 2.5}, {"delta": 0.5}, {"delta": 0.0}, {"assist_scale": float("nan")},
                {"assist_scale": 1.0, "K_ad_N_per_m": 1000.0}, {}):
        with pytest.raises(ValidationError):
            adapter.validate_python(bad)


# -- the kind's live check and the law ----------------------------------------------------

def _knee_session(mode="active-assisted", **assist):
    plant = make_plant("knee_exo", period_s=0.01)
    settings = KneeAssistSettings(**assist)
    spec, _summary = knee_law_spec(mode=mode, settings=settings, device_info=plant.info(), patient_limits=default_limits())
    create = SessionCreate(patient_id=1, device_id="exo-1", mode=mode, assist=settings)
    return SimpleNamespace(spec=create, runner=SimpleNamespace(spec=SimpleNamespace(law=spec))), spec


CTX = SimpleNamespace(compute=None)


def test_the_kind_applies_a_partial_change_and_checks_it_like_the_start():
    session, _spec = _knee_session()
    settings = apply_live_change(session.spec.assist, KneeAssistChange(assist_scale=0.7))
    assert settings.assist_scale == 0.7 and settings.delta == DELTA and settings.w_f_rad_s == 10.0
    gains = check_live_gains(CTX, session, settings)
    assert gains["assist_scale"] == 0.7 and len(gains["rule_alpha"]) == 1
    with pytest.raises(SessionError, match="not admittance gains"):
        apply_live_change(session.spec.assist, PneumaticGains(K_ad_N_per_m=1000.0, C_ad_N_s_per_m=15.0))


def test_the_kind_refuses_outside_the_set_with_the_nearest_setting_inside():
    session, _spec = _knee_session()
    settings = apply_live_change(session.spec.assist, KneeAssistChange(assist_scale=1.6))
    with pytest.raises(AssistRefused) as err:
        check_live_gains(CTX, session, settings)
    assert err.value.status == 422 and "Nearest feasible setting: assistance 100 %" in err.value.message
    nearest = apply_live_change(session.spec.assist, KneeAssistChange(**err.value.nearest))
    assert check_live_gains(CTX, session, nearest)["assist_scale"] == err.value.nearest["assist_scale"]


def test_only_an_assisted_session_changes_its_assistance_live():
    session, _spec = _knee_session("active-resistive")
    with pytest.raises(SessionError, match="only an active-assisted"):
        check_live_gains(CTX, session, session.spec.assist.model_copy(update={"assist_scale": 0.5}))


def test_a_row_keeps_its_design_when_a_live_change_stores_the_new_settings():
    kind = KINDS["knee_exo"]
    column = {"assist": KneeAssistSettings().model_dump(), "design": {"bands": []}}
    change = kind.stored({"assist": KneeAssistSettings(assist_scale=0.5).model_dump()})
    assert "design" not in change and {**column, **change}["design"] == {"bands": []}


def test_the_law_takes_a_checked_change_at_the_next_step_and_refuses_a_broken_one():
    session, spec = _knee_session()
    law = spec.build(0.01)
    gains = check_live_gains(CTX, session, session.spec.assist.model_copy(update={"assist_scale": 0.5}))
    law.set_gains(gains)
    c = law.controller
    assert c.schedule.alpha == tuple(gains["rule_alpha"]) and c.fallback_gains == (gains["fallback_alpha"], gains["fallback_beta"])
    plant = make_plant("knee_exo", period_s=0.01)
    (x_m, alpha, beta), _row = law.control(plant.read(), 0.0)
    assert (alpha, beta) == pytest.approx((gains["fallback_alpha"], gains["fallback_beta"]))  # no frequency known yet
    with pytest.raises(LawFault, match="stability bound"):
        law.set_gains({**gains, "rule_alpha": [c.params.K_h_N_m_per_rad / c.params.K_s_N_m_per_rad + 1.5]})
    with pytest.raises(LawFault, match="not usable"):
        law.set_gains({**gains, "rule_alpha": [1.0, 1.0]})  # not one rule per band
    assert c.schedule.alpha == tuple(gains["rule_alpha"])  # a refused change leaves the law as it was
    resistive, rspec = _knee_session("active-resistive")
    with pytest.raises(LawFault, match="active-assisted"):
        rspec.build(0.01).set_gains(gains)


def test_a_session_may_start_with_less_than_the_designed_assistance():
    _session, spec = _knee_session(assist_scale=0.5)
    r = design(KNEE, 10.0, DELTA)
    assert spec.schedule.alpha == pytest.approx(tuple(1 + 0.5 * (a - 1) for a in r.schedule.alpha))
    assert spec.fallback_gains == pytest.approx(scaled_gains(r.ofac.alpha, r.ofac.beta, 0.5))
    with pytest.raises(ValueError):  # beyond the set: the controller's own check refuses it before any motion
        _knee_session(assist_scale=1.5)


def test_law_gains_are_plain_numbers_for_the_recording():
    r = design(KNEE, 10.0, DELTA, exo=None)
    g = law_gains(r.schedule, (r.ofac.alpha, r.ofac.beta), assist_scale=0.9, delta=DELTA)
    assert all(isinstance(v, float) for k, v in g.items() if not k.startswith("rule_"))
    assert all(isinstance(v, float) for v in g["rule_alpha"] + g["rule_beta"])
