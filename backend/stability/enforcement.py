"""Enforcement of stability regions on admittance gains (pure part).

:func:`check_gains` answers, for one rig, one patient's leg and one planned
stroke, whether a gain setting is stable with a margin for every case the
session can meet (:func:`backend.stability.regions.robust_parameter_sets`),
and if not, why (in words a therapist understands) and which nearby setting
is. The session service calls it when a session starts and when gains change
live, and answers 422 with ``reason`` and ``nearest_stable`` when ``ok`` is
False. Passive mode's high stiffness is checked the same way: a large
``K_ad`` meets boundary 2 (the inner position loop oscillates).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np

from backend.stability.admittance_loop import RigParameters
from backend.stability.regions import (
    LegImpedance,
    robust_parameter_sets,
    robust_poles,
    schur_stable,
    characteristic_coefficients,
    validate_rig_parameters,
)
from hardware.plants.pneumatic_cylinder import TABLE1_GEOMETRY, CylinderGeometry
from hardware.profiles import load_rig_profile

__all__ = [
    "GainCheck",
    "check_gains",
    "planned_stroke_range_m",
    "gain_distance",
    "K_AD_REF_N_PER_M",
    "C_AD_REF_N_S_PER_M",
]

#: Offsets of the log-scaled gain distance (see :func:`gain_distance`).
K_AD_REF_N_PER_M = 1.0
C_AD_REF_N_S_PER_M = 1.0

# Search grid of nearest_stable: steps of 0.06 in log(1 + g / g_ref), i.e.
# about 6 % apart for gains well above the offsets.
_SEARCH_STEP = 0.06
_SEARCH_K_MAX_N_PER_M = 1e6
_SEARCH_C_MAX_N_S_PER_M = 500.0


@dataclass(frozen=True)
class GainCheck:
    """Verdict of :func:`check_gains`.

    Attributes
    ----------
    ok : bool
        Stable with the margin for every case of the robust set.
    spectral_radius : float
        Worst (largest) closed-loop spectral radius over the robust set.
    reason : str
        One or two sentences for the therapist.
    nearest_stable : dict or None
        ``{"K_ad_N_per_m", "C_ad_N_s_per_m"}``: the current gains if ``ok``,
        else the nearest grid point that passes (``None`` if none does).
    max_spectral_radius : float
        The required bound (``1 - margin``).
    margin : float
        ``1 - spectral_radius`` (negative: unstable).
    limiting_case : dict
        Parameters of the worst case and its dominant pole
        (``actuator_stiffness_N_per_m``, ``leg_mass_kg``,
        ``leg_damping_N_s_per_m``, ``leg_stiffness_N_per_m``, ``pole_re``,
        ``pole_im``, ``kind``: ``"chatter"`` (negative real pole: too soft),
        ``"oscillation"`` (complex pair: too stiff for the position loop) or
        ``"drift"`` (positive real pole), ``oscillation_hz``).
    n_cases : int
        Size of the robust set.
    """

    ok: bool
    spectral_radius: float
    reason: str
    nearest_stable: dict[str, float] | None
    max_spectral_radius: float
    margin: float
    limiting_case: dict[str, Any] = field(default_factory=dict)
    n_cases: int = 1

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


def planned_stroke_range_m(kind: str, amplitude_m: float) -> tuple[float, float]:
    """Piston range of a planned trajectory (``backend.session.trajectory.Trajectory``).

    Examples
    --------
    >>> planned_stroke_range_m("sine", 0.05)
    (-0.05, 0.05)
    >>> planned_stroke_range_m("step", -0.02)
    (-0.02, 0.0)
    """
    a = float(amplitude_m)
    if kind == "hold":
        return (0.0, 0.0)
    if kind == "step":
        return (min(0.0, a), max(0.0, a))
    if kind == "sine":
        return (-abs(a), abs(a))
    raise ValueError(f"unknown trajectory kind {kind!r}")


def gain_distance(K_ad_1: float, C_ad_1: float, K_ad_2: float, C_ad_2: float) -> float:
    """Log-scaled distance between two gain settings (the metric of ``nearest_stable``).

    ``d = hypot(u(K1) - u(K2), v(C1) - v(C2))`` with ``u(K) = ln(1 + K / 1 N/m)``
    and ``v(C) = ln(1 + C / 1 N s/m)``. Gains act multiplicatively (doubling
    the stiffness feels alike at 1 kN/m and at 10 kN/m, and the boundaries of
    seed 002 span decades), so ratios are what a therapist compares; the
    offset of one unit keeps 0 (no stiffness, no damping) at a finite
    distance and makes the metric nearly linear below one unit, where the
    gains do not matter. Both axes weigh the same: a 10 % change of ``K_ad``
    counts as much as a 10 % change of ``C_ad``.

    Examples
    --------
    >>> round(gain_distance(1000.0, 15.0, 2000.0, 15.0), 3)
    0.693
    """
    du = math.log1p(K_ad_1 / K_AD_REF_N_PER_M) - math.log1p(K_ad_2 / K_AD_REF_N_PER_M)
    dv = math.log1p(C_ad_1 / C_AD_REF_N_S_PER_M) - math.log1p(C_ad_2 / C_AD_REF_N_S_PER_M)
    return math.hypot(du, dv)


#: Spectral-radius bound when the rig profile sets none.
DEFAULT_MAX_SPECTRAL_RADIUS = 0.98


def _rig_from(rig: RigParameters | Mapping[str, Any] | str) -> RigParameters:
    if isinstance(rig, RigParameters):
        return rig
    if isinstance(rig, str):
        rig = load_rig_profile(rig)
    return RigParameters.from_profile(rig)


def _check_gain(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return value


def _classify(pole: complex, period_s: float) -> tuple[str, float]:
    if abs(pole.imag) > 1e-7 * max(abs(pole), 1.0):
        return "oscillation", abs(math.atan2(pole.imag, pole.real)) / (2.0 * math.pi * period_s)
    if pole.real < 0:
        return "chatter", 0.5 / period_s
    return "drift", 0.0


def _fmt(value: float, unit: str) -> str:
    # Three significant digits with a thin-space thousands separator: read
    # aloud at the bedside, "1 230 N/m" is clearer than "1230.4567 N/m".
    v = float(f"{value:.3g}")
    if v == 0:
        return f"0 {unit}"
    if abs(v) >= 100:
        text = f"{v:,.0f}".replace(",", "\u2009")
    else:
        text = f"{v:.{2 - int(math.floor(math.log10(abs(v))))}f}"
    return f"{text} {unit}"


def _search_grid(K_ad: float, C_ad: float, M_ad: float) -> tuple[np.ndarray, np.ndarray]:
    u_hi = math.log1p(max(_SEARCH_K_MAX_N_PER_M, 10.0 * K_ad) / K_AD_REF_N_PER_M)
    v_hi = math.log1p(max(_SEARCH_C_MAX_N_S_PER_M, 10.0 * C_ad) / C_AD_REF_N_S_PER_M)
    u = np.linspace(0.0, u_hi, int(math.ceil(u_hi / _SEARCH_STEP)) + 1)
    v = np.linspace(0.0, v_hi, int(math.ceil(v_hi / _SEARCH_STEP)) + 1)
    K = np.expm1(u) * K_AD_REF_N_PER_M
    C = np.expm1(v) * C_AD_REF_N_S_PER_M
    KK, CC = np.meshgrid(K, C)
    KK, CC = KK.ravel(), CC.ravel()
    if M_ad == 0.0:
        keep = (KK > 0) | (CC > 0)  # K = C = M = 0 is no admittance at all
        KK, CC = KK[keep], CC[keep]
    return KK, CC


def _worst(sets: list[RigParameters], K_ad: float, C_ad: float) -> tuple[float, int, complex]:
    poles = robust_poles(sets, K_ad, C_ad)
    radii = np.abs(poles).max(axis=1)
    i = int(np.argmax(radii))
    return float(radii[i]), i, complex(poles[i, np.argmax(np.abs(poles[i]))])


def _nearest_stable(
    sets: list[RigParameters], K_ad: float, C_ad: float, M_ad: float, max_spectral_radius: float
) -> dict[str, float] | None:
    KK, CC = _search_grid(K_ad, C_ad, M_ad)
    alive = np.arange(KK.size)
    # Narrow the candidates set by set: after the first few sets only the
    # (much smaller) surviving region is tested again.
    for p in sets:
        if alive.size == 0:
            return None
        coeffs, _ = characteristic_coefficients(p, KK[alive], CC[alive])
        alive = alive[schur_stable(coeffs, max_spectral_radius)]
    if alive.size == 0:
        return None
    u0, v0 = math.log1p(K_ad / K_AD_REF_N_PER_M), math.log1p(C_ad / C_AD_REF_N_S_PER_M)
    d = np.hypot(np.log1p(KK[alive] / K_AD_REF_N_PER_M) - u0, np.log1p(CC[alive] / C_AD_REF_N_S_PER_M) - v0)
    # Confirm with the eigenvalue check that the caller will repeat: a grid
    # point on the very edge could differ by round-off.
    for j in np.argsort(d, kind="stable")[:50]:
        k, c = float(KK[alive[j]]), float(CC[alive[j]])
        if _worst(sets, k, c)[0] < max_spectral_radius:
            return {"K_ad_N_per_m": k, "C_ad_N_s_per_m": c}
    return None


def check_gains(
    *,
    rig: RigParameters | Mapping[str, Any] | str,
    leg: LegImpedance | Mapping[str, float] | None = None,
    leg_std: LegImpedance | Mapping[str, float] | None = None,
    stroke_range_m: tuple[float, float] | None = None,
    K_ad: float,
    C_ad: float,
    M_ad: float = 0.0,
    max_spectral_radius: float | None = None,
    stiffness_fixed: bool = False,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> GainCheck:
    """Check admittance gains against the robust stability region.

    Parameters
    ----------
    rig : RigParameters, mapping or str
        The rig: parameters, a rig profile, or a profile name
        (``"seed-002"``). Its stiffness (a profile's
        ``nominal_stiffness_N_per_m``) is taken as ``k(0)`` of the pressure
        level, and ``k`` over the stroke follows eq. 7.
    leg : LegImpedance or mapping, optional
        The patient's identified ``(m_f, c_f, k_f)``; keys ``mass_kg``,
        ``damping_N_s_per_m``, ``stiffness_N_per_m`` (or the profile's
        ``leg_*`` names, or ``mf``/``cf``/``kf``). Default: the rig's.
    leg_std : LegImpedance or mapping, optional
        Standard errors of ``leg``; the check covers +-2 of them.
    stroke_range_m : (float, float), optional
        Piston range of the planned trajectory (see
        :func:`planned_stroke_range_m`); ``None``: mid-stroke.
    K_ad, C_ad, M_ad : float
        Admittance stiffness [N/m], damping [N s/m], inertia [kg].
    max_spectral_radius : float, optional
        Required bound on the closed-loop spectral radius. Default: the rig
        profile's ``max_spectral_radius`` when ``rig`` is a profile (seed-002:
        0.98), else 0.98: a margin of 0.02, i.e. disturbances decay at least
        2 % per 16 ms period, by a factor 1/e in under 0.8 s.
    stiffness_fixed : bool, optional
        Use the rig's stiffness as is over the stroke (it was measured or
        overridden rather than computed from pressures).
    geometry : CylinderGeometry, optional
        Cylinder for eq. 7.

    Returns
    -------
    GainCheck
        ``nearest_stable`` is the grid point closest to ``(K_ad, C_ad)`` in
        the log-scaled metric of :func:`gain_distance` (``M_ad`` kept) for
        which every case has a spectral radius below
        ``max_spectral_radius``. The grid is uniform in that metric, 0.06
        apart (about 6 %), from 0 to 1e6 N/m (or 10 x ``K_ad``) and 0 to
        500 N s/m (or 10 x ``C_ad``).

    Raises
    ------
    ValueError
        For non-finite or negative gains, all gains zero, non-physical rig or
        leg values, or a stroke range outside the cylinder.

    Examples
    --------
    >>> check_gains(rig="seed-002", K_ad=5000.0, C_ad=15.0).ok
    True
    >>> bad = check_gains(rig="seed-002", K_ad=500.0, C_ad=15.0)
    >>> bad.ok, bad.limiting_case["kind"]
    (False, 'chatter')
    """
    K_ad, C_ad, M_ad = _check_gain("K_ad", K_ad), _check_gain("C_ad", C_ad), _check_gain("M_ad", M_ad)
    if K_ad == 0 and C_ad == 0 and M_ad == 0:
        raise ValueError("at least one of K_ad, C_ad, M_ad must be positive")
    if max_spectral_radius is None:
        profile = load_rig_profile(rig) if isinstance(rig, str) else rig
        max_spectral_radius = float(profile.get("max_spectral_radius", DEFAULT_MAX_SPECTRAL_RADIUS)) if isinstance(
            profile, Mapping) else DEFAULT_MAX_SPECTRAL_RADIUS
    if not (0.0 < float(max_spectral_radius) <= 1.0):
        raise ValueError("max_spectral_radius must be in (0, 1]")
    params = validate_rig_parameters(_rig_from(rig)).replace(M_ad_kg=M_ad)
    sets = robust_parameter_sets(
        params, leg=leg, leg_std=leg_std, stroke_range_m=stroke_range_m,
        stiffness_fixed=stiffness_fixed, geometry=geometry,
    )
    rho, worst_i, pole = _worst(sets, K_ad, C_ad)
    kind, freq_hz = _classify(pole, params.period_s)
    worst = sets[worst_i]
    limiting = {
        "actuator_stiffness_N_per_m": worst.actuator_stiffness_N_per_m,
        "leg_mass_kg": worst.leg_mass_kg,
        "leg_damping_N_s_per_m": worst.leg_damping_N_s_per_m,
        "leg_stiffness_N_per_m": worst.leg_stiffness_N_per_m,
        "pole_re": pole.real,
        "pole_im": pole.imag,
        "kind": kind,
        "oscillation_hz": freq_hz,
    }
    ok = rho < max_spectral_radius
    if ok:
        nearest = {"K_ad_N_per_m": K_ad, "C_ad_N_s_per_m": C_ad}
    else:
        nearest = _nearest_stable(sets, K_ad, C_ad, M_ad, float(max_spectral_radius))
    reason = _reason(ok, rho, float(max_spectral_radius), kind, freq_hz, K_ad, C_ad, sets, worst, params, nearest)
    return GainCheck(
        ok=bool(ok),
        spectral_radius=rho,
        reason=reason,
        nearest_stable=nearest,
        max_spectral_radius=float(max_spectral_radius),
        margin=1.0 - rho,
        limiting_case=limiting,
        n_cases=len(sets),
    )


def _reason(
    ok: bool,
    rho: float,
    limit: float,
    kind: str,
    freq_hz: float,
    K_ad: float,
    C_ad: float,
    sets: list[RigParameters],
    worst: RigParameters,
    nominal: RigParameters,
    nearest: dict[str, float] | None,
) -> str:
    gains = f"K_ad = {_fmt(K_ad, 'N/m')} with C_ad = {_fmt(C_ad, 'N·s/m')}"
    over_stroke = len({p.actuator_stiffness_N_per_m for p in sets}) > 1
    over_leg = len({(p.leg_mass_kg, p.leg_damping_N_s_per_m, p.leg_stiffness_N_per_m) for p in sets}) > 1
    cases = " and ".join(
        [w for w, on in (("the planned stroke", over_stroke), ("the patient's leg uncertainty", over_leg)) if on]
    ) or "this operating point"
    if ok:
        return (
            f"{gains} is stable with margin over {cases}: worst-case spectral radius "
            f"{rho:.3f} (limit {limit:.2f})."
        )
    if kind == "chatter":
        problem = (
            "too soft for this patient on this device: the admittance would answer the leg's own "
            "inertia with ever larger corrections, and the rig would chatter and run away within a "
            "fraction of a second"
        )
        advice = "Raise K_ad or C_ad."
    elif kind == "oscillation":
        problem = (
            f"too stiff for this device's position loop: it would build up a growing oscillation "
            f"of about {freq_hz:.1f} Hz"
        )
        advice = "Lower K_ad."
    else:
        problem = "unstable: the rig would drift away slowly"
        advice = "Change K_ad or C_ad."
    if rho >= 1.0:
        text = f"{gains} is {problem}. {advice} (Spectral radius {rho:.3f}, allowed below {limit:.2f}.)"
    else:
        text = (
            f"{gains} is too close to the stability limit (spectral radius {rho:.3f}, allowed below "
            f"{limit:.2f}); a little further it would be {problem}. {advice}"
        )
    details = []
    if len({p.actuator_stiffness_N_per_m for p in sets}) > 1:
        ks = sorted({p.actuator_stiffness_N_per_m for p in sets})
        where = "stiffest" if worst.actuator_stiffness_N_per_m == ks[-1] else (
            "softest" if worst.actuator_stiffness_N_per_m == ks[0] else "intermediate")
        details.append(f"actuator stiffness {_fmt(worst.actuator_stiffness_N_per_m / 1000, 'kN/m')} ({where} point of the stroke)")
    if worst.leg_mass_kg != nominal.leg_mass_kg or worst.leg_damping_N_s_per_m != nominal.leg_damping_N_s_per_m \
            or worst.leg_stiffness_N_per_m != nominal.leg_stiffness_N_per_m:
        details.append(
            f"leg at {_fmt(worst.leg_mass_kg, 'kg')}, {_fmt(worst.leg_damping_N_s_per_m, 'N·s/m')}, "
            f"{_fmt(worst.leg_stiffness_N_per_m, 'N/m')} (within its identification error)"
        )
    if details:
        text += " Worst case: " + "; ".join(details) + "."
    if nearest is not None:
        text += (
            f" Nearest safe setting: K_ad = {_fmt(nearest['K_ad_N_per_m'], 'N/m')}, "
            f"C_ad = {_fmt(nearest['C_ad_N_s_per_m'], 'N·s/m')}."
        )
    else:
        text += " No safe setting was found for this patient and stroke; review the device settings."
    return text
