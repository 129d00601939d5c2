"""Calibrate the unknown rig parameters of seed 002 and write ``hardware/profiles/seed-002.json``.

Run as ``python -m backend.stability.calibrate_seed_002`` (deterministic; no
random numbers, fixed starting points).

The paper (Fathi & Najafi 2015) reports stability boundaries but not the
moving mass ``m``, actuator damping ``c``, valve/chamber lag ``tau_a`` or the
inner PD gains ``K_P, K_D``. They are calibrated here so that the discrete
closed loop of :mod:`backend.stability.admittance_loop` reproduces:

* Fig. 11: at ``k = 10 kN/m``, ``C_ad = 15 N s/m``, ``M_ad = 0`` the loop is
  stable for ``969 < K_ad < 21265 N/m`` (real pole below, complex pair above);
* Fig. 12: at ``k = 33 kN/m``, ``C_ad = 12 N s/m`` there is a single
  boundary for ``K_ad`` up to ``1e6 N/m``;

with the leg impedance fixed at the 003 candidate (``m_f = 18.1 kg``,
``k_f = 1987 N/m``, ``c_f = 211 N s/m``), and it then reports which rows of
Table 2 (directions of the boundary shifts) hold.

Procedure
---------
1. **In-range attempt.** Bounded least squares on all five unknowns (log
   scale) inside the "plausible" box ``m in [1, 5] kg``,
   ``c in [10, 300] N s/m``, ``tau_a in [5, 100] ms``. With ``c_f = 211`` the
   best point sits on the corner ``m = 5``, ``c = 10``, ``tau_a = 0.1`` and
   still misses boundary 2 by about 30 %: the leg damping alone keeps the
   complex pair too well damped. (With ``c_f = 21.1``, another reading of the
   printed "211/", the box is feasible; the brief fixes 211, so it is kept.)
2. **Extended lag.** Because step 1 fails, ``tau_a`` is allowed beyond 0.1 s
   (``m`` and ``c`` stay in their ranges). The scan printed by the script
   shows that solutions appear between ``tau_a = 0.18`` and ``0.20 s`` (at the
   threshold ``K_D`` collapses to 0) and exist above. The chosen values, each documented at
   ``CHOSEN`` below, are ``m = 5 kg``, ``c = 20 N s/m``, ``tau_a = 0.2 s``;
   ``K_P, K_D`` are then solved from the two Fig. 11 boundaries.
3. **Checks.** Fig. 12 single boundary, Table 2 directions (+10 % steps),
   Fig. 10 slopes, and the dominant-pole kinds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from backend.stability.admittance_loop import (
    RigParameters,
    closed_loop_poles,
    controller_coefficients,
    stability_boundaries,
)

__all__ = [
    "TARGETS",
    "LEG_003",
    "PLAUSIBLE_RANGES",
    "CHOSEN",
    "ALTERNATIVE_C_F_21_1",
    "TABLE2_EXPECTED",
    "boundary_pair",
    "solve_gains",
    "table2_effects",
    "calibrate",
    "main",
]

REPO_ROOT = Path(__file__).resolve().parents[2]
PROFILE_PATH = REPO_ROOT / "hardware" / "profiles" / "seed-002.json"
SCRIPT_REL = "backend/stability/calibrate_seed_002.py"

PERIOD_S = 0.016  # T_PWM, Table 1

TARGETS: dict[str, Any] = {
    "fig11": {
        "actuator_stiffness_N_per_m": 10000.0,
        "C_ad_N_s_per_m": 15.0,
        "M_ad_kg": 0.0,
        "boundary_1_K_ad_N_per_m": 969.0,
        "boundary_2_K_ad_N_per_m": 21265.0,
        "tolerance_rel": 1e-3,
    },
    "fig12": {
        "actuator_stiffness_N_per_m": 33000.0,
        "C_ad_N_s_per_m": 12.0,
        "M_ad_kg": 0.0,
        "K_ad_max_N_per_m": 1e6,
        "n_boundaries": 1,
    },
}

#: Leg impedance of 003 (subject 1, configuration 1, 1-DOF PEM fit).
LEG_003 = {"leg_mass_kg": 18.1, "leg_damping_N_s_per_m": 211.0, "leg_stiffness_N_per_m": 1987.0}

#: Plausibility box of the brief (log-scale bounds for the in-range attempt).
PLAUSIBLE_RANGES = {
    "moving_mass_kg": (1.0, 5.0),
    "viscous_damping_N_s_per_m": (10.0, 300.0),
    "tau_a_s": (0.005, 0.1),
}

#: Values fixed in step 2, with the reason for each.
CHOSEN = {
    # Upper end of the 1-5 kg range: piston + 16 mm x 250 mm rod of a DSNU-50
    # (~1 kg) plus foot support, DBBP-40 load cell and adapters. The heavy
    # end is needed: boundary 2 falls with m (Table 2), and at m < 5 kg the
    # required lag grows further beyond 0.1 s.
    "moving_mass_kg": 5.0,
    # Low end of "tens of N s/m": seal friction of a lubricated 50 mm
    # cylinder. Boundary 2 rises with c, so a small c is required: at
    # tau_a = 0.2 s, c = 30 already pushes K_D down to ~6 N s/m. 20 is off the
    # 10 N s/m edge while leaving a real derivative action (K_D ~ 35 N s/m).
    "viscous_damping_N_s_per_m": 20.0,
    # Twice the brief's rough 100 ms ceiling, forced by step 1. Physically it
    # is the force-following lag of two 1/8" on/off valves PWM-driven at
    # 16 ms filling ~250 cm^3 chambers; ~0.1-0.2 s is typical of such
    # servo-pneumatic force loops.
    "tau_a_s": 0.2,
}

#: Alternative examined in step 4 (not shipped): the printed "211/" read as
#: c_f = 21.1 N s/m, with m, c, tau_a inside the plausible box.
ALTERNATIVE_C_F_21_1 = {
    "leg_damping_N_s_per_m": 21.1,
    "moving_mass_kg": 3.0,
    "viscous_damping_N_s_per_m": 50.0,
    "tau_a_s": 0.08,
}
_ALTERNATIVE_GAIN_START = (2.5e4, 50.0)

# Initial guess for (K_P, K_D) in step 2; found by the scan, kept fixed for
# determinism.
_GAIN_START = (8.0e4, 50.0)

#: Table 2: effect of increasing each parameter on boundary 1, boundary 2 and
#: the stable range (B_c1 > k case).
TABLE2_EXPECTED = {
    "actuator_stiffness_N_per_m": ("up", "up", "enlarges"),
    "viscous_damping_N_s_per_m": ("down", "up", "enlarges"),
    "moving_mass_kg": ("down", "down", "shrinks"),
    "leg_stiffness_N_per_m": ("none", "small", "unchanged"),
    "leg_damping_N_s_per_m": ("none", "up", "enlarges"),
    "leg_mass_kg": ("up", "down", "shrinks"),
    "Kp_N_per_m": ("up", "down", "shrinks"),
    "Kd_N_s_per_m": ("up", "up", "shifts up"),
}

# "~no effect" / "very small": |elasticity| below this, i.e. less than 0.5 %
# boundary shift for the +10 % parameter step.
_NEGLIGIBLE_ELASTICITY = 0.05
_TABLE2_STEP_REL = 0.10


def boundary_pair(params: RigParameters, C_ad_N_s_per_m: float, K_ad_max_N_per_m: float = 1e6) -> tuple[float, float]:
    """First stabilising and first destabilising ``K_ad`` (``nan`` if absent).

    Parameters
    ----------
    params : RigParameters
    C_ad_N_s_per_m : float
    K_ad_max_N_per_m : float, optional

    Returns
    -------
    boundary_1, boundary_2 : float
    """
    found = stability_boundaries(params, C_ad_N_s_per_m, K_ad_max_N_per_m=K_ad_max_N_per_m)
    b1 = [b.K_ad_N_per_m for b in found if b.becomes_stable]
    b2 = [b.K_ad_N_per_m for b in found if not b.becomes_stable and b1 and b.K_ad_N_per_m > b1[0]]
    return (b1[0] if b1 else math.nan), (b2[0] if b2 else math.nan)


def _fig11_residual(params: RigParameters) -> np.ndarray:
    t = TARGETS["fig11"]
    b1, b2 = boundary_pair(params.replace(actuator_stiffness_N_per_m=t["actuator_stiffness_N_per_m"]), t["C_ad_N_s_per_m"])
    # A missing boundary is mapped to a far-away value so that the least
    # squares sees a large but finite residual and keeps searching.
    b1 = 1.0 if math.isnan(b1) else b1
    b2 = 1e7 if math.isnan(b2) else b2
    return np.array([math.log(b1 / t["boundary_1_K_ad_N_per_m"]), math.log(b2 / t["boundary_2_K_ad_N_per_m"])])


def _base(**overrides: float) -> RigParameters:
    values = dict(
        moving_mass_kg=CHOSEN["moving_mass_kg"],
        viscous_damping_N_s_per_m=CHOSEN["viscous_damping_N_s_per_m"],
        actuator_stiffness_N_per_m=TARGETS["fig11"]["actuator_stiffness_N_per_m"],
        tau_a_s=CHOSEN["tau_a_s"],
        Kp_N_per_m=_GAIN_START[0],
        Kd_N_s_per_m=_GAIN_START[1],
        period_s=PERIOD_S,
        M_ad_kg=0.0,
        **LEG_003,
    )
    values.update(overrides)
    return RigParameters(**values)


def _in_range_attempt() -> tuple[dict[str, float], np.ndarray]:
    names = ["moving_mass_kg", "viscous_damping_N_s_per_m", "tau_a_s", "Kp_N_per_m", "Kd_N_s_per_m"]
    lo = np.log([PLAUSIBLE_RANGES[n][0] for n in names[:3]] + [1e3, 1e-2])
    hi = np.log([PLAUSIBLE_RANGES[n][1] for n in names[:3]] + [1e6, 1e3])
    # Deterministic starts: the favourable corner found by exploration, the
    # box centre, and an opposite corner.
    starts = [
        np.log([5.0, 10.0, 0.1, 4.6e4, 1.0]),
        0.5 * (lo + hi),
        np.log([1.5, 200.0, 0.02, 2e4, 30.0]),
    ]
    best = None
    for z0 in starts:
        res = least_squares(
            lambda z: _fig11_residual(_base(**dict(zip(names, np.exp(z))))),
            np.clip(z0, lo + 1e-9, hi - 1e-9),
            bounds=(lo, hi),
            diff_step=1e-4,
        )
        if best is None or res.cost < best.cost:
            best = res
    return dict(zip(names, np.exp(best.x).tolist())), best.fun


def solve_gains(params: RigParameters, start: tuple[float, float] = _GAIN_START) -> tuple[RigParameters, np.ndarray]:
    """Solve ``(K_P, K_D)`` so that the Fig. 11 boundaries are met.

    Parameters
    ----------
    params : RigParameters
        Rig with ``m, c, tau_a`` and the leg set.
    start : (float, float)
        Initial ``(K_P, K_D)``.

    Returns
    -------
    params : RigParameters
        With the solved gains.
    residual : ndarray
        ``log`` ratios of achieved to target boundaries.
    """
    lo, hi = np.log([1e3, 1e-2]), np.log([1e6, 1e3])

    def fun(z: np.ndarray) -> np.ndarray:
        return _fig11_residual(params.replace(Kp_N_per_m=math.exp(z[0]), Kd_N_s_per_m=math.exp(z[1])))

    res = least_squares(fun, np.log(start), bounds=(lo, hi), diff_step=1e-6, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    out = params.replace(Kp_N_per_m=math.exp(res.x[0]), Kd_N_s_per_m=math.exp(res.x[1]))
    return out, res.fun


def _tau_scan() -> list[tuple[float, float, float, float]]:
    """Smallest-lag scan at the chosen ``m, c``: (tau_a, K_P, K_D, max |residual|)."""
    rows = []
    start = _GAIN_START
    for tau in (0.10, 0.14, 0.18, 0.20, 0.25):
        p, r = solve_gains(_base(tau_a_s=tau), start)
        rows.append((tau, p.Kp_N_per_m, p.Kd_N_s_per_m, float(np.max(np.abs(r)))))
    return rows


def _classify(delta: float, elasticity: float, expected: str) -> bool:
    if expected == "up":
        return delta > 0.0
    if expected == "down":
        return delta < 0.0
    # "none" / "small" / "unchanged"
    return abs(elasticity) < _NEGLIGIBLE_ELASTICITY


def table2_effects(params: RigParameters, C_ad_N_s_per_m: float = 15.0) -> dict[str, dict[str, Any]]:
    """Direction of the boundary shifts for a +10 % step of each Table 2 parameter.

    Parameters
    ----------
    params : RigParameters
        Calibrated rig at the Fig. 11 operating point.
    C_ad_N_s_per_m : float, optional

    Returns
    -------
    dict
        Per parameter: elasticities of boundary 1, boundary 2 and the stable
        width ``B2 - B1``, the expected directions and whether each column and
        the whole row hold.
    """
    b1, b2 = boundary_pair(params, C_ad_N_s_per_m)
    width = b2 - b1
    out: dict[str, dict[str, Any]] = {}
    for name, (exp1, exp2, exp_range) in TABLE2_EXPECTED.items():
        q = params.replace(**{name: getattr(params, name) * (1.0 + _TABLE2_STEP_REL)})
        c1, c2 = boundary_pair(q, C_ad_N_s_per_m)
        d1, d2, dw = c1 - b1, c2 - b2, (c2 - c1) - width
        e1 = d1 / b1 / _TABLE2_STEP_REL
        e2 = d2 / b2 / _TABLE2_STEP_REL
        ew = dw / width / _TABLE2_STEP_REL
        ok1 = _classify(d1, e1, exp1)
        ok2 = _classify(d2, e2, exp2)
        if exp_range == "enlarges":
            okr = dw > 0.0
        elif exp_range == "shrinks":
            okr = dw < 0.0
        elif exp_range == "shifts up":
            okr = d1 > 0.0 and d2 > 0.0
        else:
            okr = abs(ew) < _NEGLIGIBLE_ELASTICITY
        out[name] = {
            "expected": [exp1, exp2, exp_range],
            "delta_boundary_1_N_per_m": d1,
            "delta_boundary_2_N_per_m": d2,
            "elasticity_boundary_1": e1,
            "elasticity_boundary_2": e2,
            "elasticity_width": ew,
            "holds": [ok1, ok2, okr],
            "row_holds": bool(ok1 and ok2 and okr),
        }
    return out


def _round_sig(x: float, digits: int = 7) -> float:
    return float(f"{x:.{digits}g}")


def calibrate(verbose: bool = True) -> dict[str, Any]:
    """Run the calibration and return the profile dictionary.

    Parameters
    ----------
    verbose : bool, optional
        Print each step.

    Returns
    -------
    dict
        The profile, ready to be written as JSON.
    """
    say = print if verbose else (lambda *a, **k: None)
    t11, t12 = TARGETS["fig11"], TARGETS["fig12"]
    say("seed-002 calibration: leg impedance fixed at 003 candidate", LEG_003)

    say("step 1: in-range attempt (m 1-5 kg, c 10-300 N s/m, tau_a 5-100 ms) ...")
    in_range, in_res = _in_range_attempt()
    in_ok = bool(np.max(np.abs(in_res)) < math.log1p(t11["tolerance_rel"]))
    say("  best:", {k: round(v, 4) for k, v in in_range.items()})
    say("  boundary errors: %+.1f %% (B1), %+.1f %% (B2) -> %s"
        % (100 * math.expm1(in_res[0]), 100 * math.expm1(in_res[1]), "feasible" if in_ok else "NOT feasible in range"))

    if in_ok:
        # Not the case with c_f = 211; kept so that the script stays valid if
        # the leg values change.
        rig = _base(**in_range)
        method = "in-range least squares on (m, c, tau_a, K_P, K_D)"
    else:
        say("step 2: extend tau_a beyond 0.1 s at m = %.1f kg, c = %.0f N s/m; scan:"
            % (CHOSEN["moving_mass_kg"], CHOSEN["viscous_damping_N_s_per_m"]))
        for tau, kp, kd, r in _tau_scan():
            say("  tau_a = %.2f s: K_P = %8.0f N/m, K_D = %7.2f N s/m, max |log error| = %.2e%s"
                % (tau, kp, kd, r, "" if r < 1e-6 else "  (infeasible)"))
        rig, res = solve_gains(_base())
        method = ("m, c, tau_a fixed (see CHOSEN in the script), K_P and K_D solved by least squares "
                  "on the log boundary errors of Fig. 11")
        say("  chosen tau_a = %.2f s -> K_P = %.3f N/m, K_D = %.4f N s/m" % (rig.tau_a_s, rig.Kp_N_per_m, rig.Kd_N_s_per_m))

    # Ship rounded values and verify with exactly what is shipped.
    rig = rig.replace(
        moving_mass_kg=_round_sig(rig.moving_mass_kg),
        viscous_damping_N_s_per_m=_round_sig(rig.viscous_damping_N_s_per_m),
        tau_a_s=_round_sig(rig.tau_a_s),
        Kp_N_per_m=_round_sig(rig.Kp_N_per_m),
        Kd_N_s_per_m=_round_sig(rig.Kd_N_s_per_m),
    )

    say("step 3: checks with the shipped (7-digit) values")
    fig11 = stability_boundaries(rig, t11["C_ad_N_s_per_m"])
    b1, b2 = boundary_pair(rig, t11["C_ad_N_s_per_m"])
    for b in fig11:
        say("  Fig. 11: K_ad = %.3f N/m (%s pole, %s above)" % (b.K_ad_N_per_m, b.pole_kind, "stable" if b.becomes_stable else "unstable"))
    err1, err2 = b1 / t11["boundary_1_K_ad_N_per_m"] - 1, b2 / t11["boundary_2_K_ad_N_per_m"] - 1
    say("  errors: %+.2e (B1), %+.2e (B2)" % (err1, err2))
    if not (abs(err1) < t11["tolerance_rel"] and abs(err2) < t11["tolerance_rel"]):
        raise RuntimeError("calibration missed the Fig. 11 boundaries")

    rig12 = rig.replace(actuator_stiffness_N_per_m=t12["actuator_stiffness_N_per_m"])
    fig12 = stability_boundaries(rig12, t12["C_ad_N_s_per_m"], K_ad_max_N_per_m=t12["K_ad_max_N_per_m"], n_grid=2000)
    say("  Fig. 12:", [(round(b.K_ad_N_per_m, 1), b.pole_kind, b.becomes_stable) for b in fig12])
    if len(fig12) != t12["n_boundaries"]:
        raise RuntimeError("Fig. 12 single-boundary condition not met")

    small = closed_loop_poles(rig, 0.5 * b1, t11["C_ad_N_s_per_m"])
    dom_small = small[np.argmax(np.abs(small))]
    say("  dominant pole at K_ad = B1/2: %.4f%+.4fj (Fig. 11: negative real)" % (dom_small.real, dom_small.imag))

    # Fig. 10 shapes: slopes dK_ad/dC_ad of both boundaries around C_ad = 15.
    lo_c, hi_c = boundary_pair(rig, 10.0), boundary_pair(rig, 20.0)
    slope1 = (hi_c[0] - lo_c[0]) / 10.0
    slope2 = (hi_c[1] - lo_c[1]) / 10.0
    say("  Fig. 10 slopes around C_ad = 15: B1 %.1f (N/m)/(N s/m), B2 %.1f (N/m)/(N s/m)" % (slope1, slope2))

    bc1, _ = controller_coefficients(rig)
    say("  B_c1 = K_P + K_D/T = %.0f N/m (> k = %.0f N/m: %s)" % (bc1, rig.actuator_stiffness_N_per_m, bc1 > rig.actuator_stiffness_N_per_m))

    t2 = table2_effects(rig, t11["C_ad_N_s_per_m"])
    say("  Table 2 (+10 % steps; elasticities B1 / B2 / width):")
    for name, row in t2.items():
        say("    %-28s %+8.4f %+8.4f %+8.4f  expected %-26s %s"
            % (name, row["elasticity_boundary_1"], row["elasticity_boundary_2"], row["elasticity_width"],
               "/".join(row["expected"]), "holds" if row["row_holds"] else "FAILS " + str(row["holds"])))
    b2_strong = ["actuator_stiffness_N_per_m", "viscous_damping_N_s_per_m", "Kp_N_per_m"]
    strong = min(abs(t2[n]["elasticity_boundary_2"]) for n in b2_strong)
    others = max(abs(t2[n]["elasticity_boundary_2"]) for n in t2 if n not in b2_strong)
    say("  'k, c, K_P affect B2 much more than the others': %s (min %.3f vs max other %.3f)"
        % (strong > others, strong, others))
    say("  Fig. 10 'boundary 2 gently rising with C_ad': %s" % (slope2 > 0.0))

    say("step 4: alternative (not shipped): c_f = 21.1 N s/m, in-range m, c, tau_a", ALTERNATIVE_C_F_21_1)
    alt, alt_res = solve_gains(_base(**ALTERNATIVE_C_F_21_1), _ALTERNATIVE_GAIN_START)
    alt_b = boundary_pair(alt, t11["C_ad_N_s_per_m"])
    alt_t2 = table2_effects(alt, t11["C_ad_N_s_per_m"])
    alt_fig12 = stability_boundaries(
        alt.replace(actuator_stiffness_N_per_m=t12["actuator_stiffness_N_per_m"]),
        t12["C_ad_N_s_per_m"], K_ad_max_N_per_m=t12["K_ad_max_N_per_m"], n_grid=2000)
    alt_slope2 = (boundary_pair(alt, 20.0)[1] - boundary_pair(alt, 10.0)[1]) / 10.0
    alt_bc1, _ = controller_coefficients(alt)
    say("  K_P = %.1f N/m, K_D = %.2f N s/m (B_c1 = %.0f N/m), boundaries %.1f / %.1f N/m, "
        "Fig. 12 boundaries %d, Table 2 rows holding %d/8, B2 slope %+.1f"
        % (alt.Kp_N_per_m, alt.Kd_N_s_per_m, alt_bc1, alt_b[0], alt_b[1], len(alt_fig12),
           sum(r["row_holds"] for r in alt_t2.values()), alt_slope2))

    profile: dict[str, Any] = {
        "name": "seed-002",
        "period_s": PERIOD_S,
        "moving_mass_kg": rig.moving_mass_kg,
        "viscous_damping_N_s_per_m": rig.viscous_damping_N_s_per_m,
        "tau_a_s": rig.tau_a_s,
        "Kp_N_per_m": rig.Kp_N_per_m,
        "Kd_N_s_per_m": rig.Kd_N_s_per_m,
        "leg_mass_kg": LEG_003["leg_mass_kg"],
        "leg_damping_N_s_per_m": LEG_003["leg_damping_N_s_per_m"],
        "leg_stiffness_N_per_m": LEG_003["leg_stiffness_N_per_m"],
        "nominal_stiffness_N_per_m": t11["actuator_stiffness_N_per_m"],
        # The enforcement margin of this rig (issue 5: 0.98 by default, set per rig).
        "max_spectral_radius": 0.98,
        "calibration": {
            "targets": TARGETS,
            "achieved": {
                "fig11": {
                    "boundary_1_K_ad_N_per_m": b1,
                    "boundary_2_K_ad_N_per_m": b2,
                    "relative_error": [err1, err2],
                    "pole_kinds": [b.pole_kind for b in fig11],
                },
                "fig12": {
                    "boundaries_K_ad_N_per_m": [b.K_ad_N_per_m for b in fig12],
                    "pole_kinds": [b.pole_kind for b in fig12],
                },
                "fig10_slopes_N_per_m_per_N_s_per_m": {"boundary_1": slope1, "boundary_2": slope2},
                "B_c1_N_per_m": bc1,
                "table2_rows_holding": [n for n, r in t2.items() if r["row_holds"]],
                "table2_rows_failing": [n for n, r in t2.items() if not r["row_holds"]],
                "table2": t2,
                "b2_dominated_by_k_c_Kp": bool(strong > others),
            },
            "method": method,
            "in_range_attempt": {
                "ranges": PLAUSIBLE_RANGES,
                "best": in_range,
                "boundary_relative_error": [math.expm1(float(in_res[0])), math.expm1(float(in_res[1]))],
                "feasible": in_ok,
            },
            "alternative_c_f_21_1": {
                "fixed": ALTERNATIVE_C_F_21_1,
                "Kp_N_per_m": alt.Kp_N_per_m,
                "Kd_N_s_per_m": alt.Kd_N_s_per_m,
                "B_c1_N_per_m": alt_bc1,
                "fig11_boundaries_K_ad_N_per_m": list(alt_b),
                "fig12_n_boundaries": len(alt_fig12),
                "table2_rows_holding": [n for n, r in alt_t2.items() if r["row_holds"]],
                "fig10_boundary_2_slope": alt_slope2,
            },
            "notes": [
                "tau_a = 0.2 s exceeds the rough 5-100 ms range: with c_f = 211 N s/m no point with "
                "m <= 5 kg, c >= 10 N s/m, tau_a <= 0.1 s reaches both Fig. 11 boundaries.",
                "Reading the printed '211/' as c_f = 21.1 N s/m makes the in-range box feasible (see "
                "alternative_c_f_21_1), but gives the leg a damping ratio of about 0.06 and a K/C ratio "
                "of 94 1/s, against 8.6 1/s for the joint values of 003 Table 5; 211 is kept.",
                "Boundary 1 crosses at z = -1, so (M_ad = 0) it depends on K_ad + 2 C_ad/T only: its slope in "
                "the (C_ad, K_ad) plane is -2/T = -125 (N/m)/(N s/m) for any calibration.",
                "Table 2 is checked with +10 % steps; 'no effect'/'very small' means |elasticity| < 0.05.",
            ],
            "script": SCRIPT_REL,
        },
    }
    return profile


def main() -> None:
    """Calibrate and write ``hardware/profiles/seed-002.json``."""
    profile = calibrate(verbose=True)
    PROFILE_PATH.write_text(json.dumps(profile, indent=2) + "\n", encoding="utf-8")
    print("wrote", PROFILE_PATH.relative_to(REPO_ROOT).as_posix())


if __name__ == "__main__":
    main()
