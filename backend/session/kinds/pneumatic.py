"""The servo-pneumatic rig (seed 002): admittance gains checked against the robust stable region."""

from __future__ import annotations

from backend.session.admittance import AdmittanceGains
from backend.session.errors import SessionError
from backend.session.kinds.base import DeviceKind, KindContext
from backend.session.pneumatic_law import PneumaticAdmittanceSpec
from backend.session.schemas import PneumaticGains, SessionCreate
from backend.session.trajectory import Trajectory
from backend.stability.enforcement import check_gains, planned_stroke_range_m
from hardware.plants.pneumatic_cylinder import CylinderGeometry

__all__ = ["KIND", "effective_limits"]

# Keep the stroke's last 5 mm free: x_c never asks for the end cushion.
_STROKE_MARGIN_M = 0.005


def effective_limits(*, device_info: dict, patient_limits: dict) -> dict:
    """The patient's limits narrowed to the device's hard limits (never widened).

    Returns ``x_c_m`` (the commanded-position range) and ``max_force_N``.

    Examples
    --------
    >>> info = {"hard_limits": {"x_m": [-0.125, 0.125], "force_N": [-1100.0, 1100.0]}}
    >>> effective_limits(device_info=info, patient_limits={"stroke_m": [-0.2, 0.05], "max_interaction_force_N": 300.0})
    {'x_c_m': (-0.12, 0.05), 'max_force_N': 300.0}
    """
    hard = device_info["hard_limits"]
    lo = max(hard["x_m"][0] + _STROKE_MARGIN_M, patient_limits["stroke_m"][0])
    hi = min(hard["x_m"][1] - _STROKE_MARGIN_M, patient_limits["stroke_m"][1])
    force = min(float(hard["force_N"][1]), float(patient_limits["max_interaction_force_N"]))
    return {"x_c_m": (round(lo, 6), round(hi, 6)), "max_force_N": force}


def check_stable(ctx: KindContext, spec: SessionCreate, *, simulated: bool, leg: dict | None = None) -> None:
    """Refuse gains outside the robust stable region (422 with the nearest stable ones):
    every actuator stiffness along the planned stroke and, when the patient has
    an identified leg, every corner of its +-2 standard-error box.

    ``ctx.allow_unstable_on_simulators`` lets a simulated rig run them anyway: an
    engineer's switch to show instability (and the tests that must), never
    honoured for a real device.
    """
    if simulated and ctx.allow_unstable_on_simulators:
        return
    g, t = spec.gains, spec.trajectory
    verdict = check_gains(
        rig=ctx.rig_profile,
        leg=leg["leg"] if leg else None,
        leg_std=leg["leg_std"] if leg else None,
        stroke_range_m=planned_stroke_range_m(t.kind, t.amplitude_m),
        K_ad=g.K_ad_N_per_m,
        C_ad=g.C_ad_N_s_per_m,
        M_ad=g.M_ad_kg,
    )
    if not verdict.ok:
        nearest = verdict.nearest_stable
        hint = (
            f" Nearest stable gains: K_ad = {nearest['K_ad_N_per_m']:.0f} N/m, C_ad = {nearest['C_ad_N_s_per_m']:.1f} N·s/m."
            if nearest
            else " No nearby gains are stable for this rig."
        )
        raise SessionError(422, f"{verdict.reason}{hint}")


def build(ctx: KindContext, spec: SessionCreate, *, info: dict, patient_limits: dict, patient_leg: dict | None):
    """The admittance law of seed 002, its gains checked against the robust region.

    ``patient_leg`` is the patient's identified leg at the foot
    (:func:`backend.identification.service.latest_leg`): the gains are checked
    against it within +-2 standard errors, or against the rig profile's leg.
    """
    if (info.get("setup") or {}).get("name") == "identification":
        raise SessionError(409, "the rig is set up for identification (the cylinder on the sole of the leg); "
                                "an admittance session needs the seed-002 set-up: finish or stop the identification run first")
    limits = effective_limits(device_info=info, patient_limits=patient_limits)
    t = spec.trajectory
    check_stable(ctx, spec, simulated=bool(info.get("simulated")), leg=patient_leg)
    if t.kind != "hold" and not (limits["x_c_m"][0] <= -abs(t.amplitude_m) and abs(t.amplitude_m) <= limits["x_c_m"][1]):
        raise SessionError(
            422, f"trajectory amplitude {t.amplitude_m} m leaves the patient's stroke range {list(limits['x_c_m'])} m"
        )
    g = spec.gains
    law = PneumaticAdmittanceSpec(
        gains=AdmittanceGains(g.K_ad_N_per_m, g.C_ad_N_s_per_m, g.M_ad_kg),
        inner_pd=ctx.inner_pd,
        x_c_limits_m=limits["x_c_m"],
        max_force_N=limits["max_force_N"],
        trajectory=Trajectory(t.kind, t.amplitude_m, t.frequency_hz),
        geometry=CylinderGeometry(**info["parameters"]["geometry"]),
    )
    settings = {
        "gains": g.model_dump(),
        "trajectory": t.model_dump(),
        "limits": {"x_c_m": list(limits["x_c_m"]), "max_force_N": limits["max_force_N"]},
        # Which leg the gains were checked against (None: the rig profile's).
        "stability_leg": patient_leg,
    }
    return law, settings


def check_live_gains(ctx: KindContext, session, gains: PneumaticGains) -> dict:
    """New gains for a running session, checked against the leg it started with."""
    proposed = session.spec.model_copy(update={"gains": gains})
    check_stable(ctx, proposed, simulated=session.simulated, leg=session.stability_leg)
    checked = AdmittanceGains(gains.K_ad_N_per_m, gains.C_ad_N_s_per_m, gains.M_ad_kg)  # validated, sent as a dict
    return {"K_ad_N_per_m": checked.K_ad_N_per_m, "C_ad_N_s_per_m": checked.C_ad_N_s_per_m, "M_ad_kg": checked.M_ad_kg}


KIND = DeviceKind(
    name="pneumatic",
    label="the pneumatic rig",
    settings_field="gains",
    settings_model=PneumaticGains,
    settings_noun="admittance gains",
    default_settings=False,
    build=build,
    stored=lambda settings: settings["gains"],
    # An identification session (backend.session.kinds.identification) keeps its force gain there, not admittance gains.
    read_stored=lambda column: {"gains": None if "identification" in (column or {}) else column},
    check_live_gains=check_live_gains,
)
