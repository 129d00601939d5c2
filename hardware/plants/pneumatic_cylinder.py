"""Double-acting pneumatic cylinder of the seed-002 leg rig (eqs. 4-8, Table 1).

Static (quasi-isothermal) relations of a Festo DSNU-50-250 type cylinder:
chamber volumes, piston force, pneumatic stiffness and the stiffness
equilibrium. Positions are measured from mid-stroke, positive towards
chamber 2 (chamber 1 grows with ``x``); pressures are absolute.

The relations (Fathi & Najafi 2015, digest section 002.2)::

    V1 = Vs1 + A1 (L/2 + x),   V2 = Vs2 + A2 (L/2 - x)       (eq. 6 denominators)
    P_i = m_i R T / V_i                                       (eq. 6)
    F_p = P1 A1 - P2 A2 - Pa Ar                               (eq. 4)
    k   = -dF_p/dx = P1 A1^2 / V1 + P2 A2^2 / V2              (eq. 7, fixed m_i)

The stiffness equilibrium ``x_e`` is where ``F_p = 0`` for the air masses
currently in the chambers. Eq. 8 as printed is only its ``x = 0`` case; the
digest's inferred full form, with ``n_i = P_i V_i = m_i R T`` (constant at
fixed air mass), ``a = Vs1/A1 + L/2`` and ``b = Vs2/A2 + L/2``, is::

    (n1 (b - x) - n2 (a + x)) / (Pa Ar) - (a + x)(b - x) = 0

a quadratic in ``x`` with exactly one root in ``(-a, b)`` (the force is
strictly decreasing there); it is accepted only inside the stroke.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "CylinderGeometry",
    "TABLE1_GEOMETRY",
    "chamber_volumes_m3",
    "chamber_pressures_from_air_masses",
    "air_masses_kg",
    "piston_force_N",
    "stiffness_from_pressures",
    "stiffness_equilibrium_from_air_masses",
    "stiffness_equilibrium_m",
    "chamber_pressures_for",
]


@dataclass(frozen=True)
class CylinderGeometry:
    """Geometry and gas constants of the cylinder (defaults: seed 002 Table 1).

    Parameters
    ----------
    area_1_m2 : float
        Piston area on the cap side, chamber 1 (``A1``).
    area_2_m2 : float
        Annular piston area on the rod side, chamber 2 (``A2``).
    rod_area_m2 : float
        Rod cross-section (``Ar``); ambient pressure acts on it.
    ambient_pressure_Pa : float
        Ambient (absolute) pressure ``Pa``.
    gas_constant_J_per_kg_K : float
        Specific gas constant of air ``R`` (Table 1 gives 287, although the
        text calls it "universal").
    temperature_K : float
        Air temperature ``T`` (isothermal model).
    stroke_m : float
        Stroke ``L``; ``x`` ranges over ``[-L/2, L/2]``.
    dead_volume_1_m3, dead_volume_2_m3 : float
        Dead volumes ``Vs1``, ``Vs2``.

    Notes
    -----
    Table 1 is consistent with a 50 mm bore and a 16 mm rod:
    ``A1 - A2 = 2.0e-4 ~ Ar``.
    """

    area_1_m2: float = 1.96e-3
    area_2_m2: float = 1.76e-3
    rod_area_m2: float = 2.01e-4
    ambient_pressure_Pa: float = 0.96e5
    gas_constant_J_per_kg_K: float = 287.0
    temperature_K: float = 295.0
    stroke_m: float = 0.25
    dead_volume_1_m3: float = 6.5e-6
    dead_volume_2_m3: float = 5.9e-6


#: Table 1 of seed 002.
TABLE1_GEOMETRY = CylinderGeometry()


def _check_in_stroke(x_m: np.ndarray, geometry: CylinderGeometry) -> None:
    # A small tolerance so that the exact end positions (+-L/2) are accepted
    # despite round-off in callers' arithmetic.
    half = 0.5 * geometry.stroke_m
    if np.any(np.abs(x_m) > half * (1.0 + 1e-12)):
        raise ValueError(f"position outside the stroke [-{half}, {half}] m")


def chamber_volumes_m3(
    x_m: float | np.ndarray, geometry: CylinderGeometry = TABLE1_GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """Chamber volumes ``(V1, V2)`` at piston position ``x`` (eq. 6).

    Parameters
    ----------
    x_m : float or ndarray
        Piston position from mid-stroke [m], within ``[-L/2, L/2]``.
    geometry : CylinderGeometry, optional

    Returns
    -------
    V1_m3, V2_m3 : ndarray

    Examples
    --------
    >>> v1, v2 = chamber_volumes_m3(0.0)
    >>> round(float(v1) * 1e6, 2), round(float(v2) * 1e6, 2)
    (251.5, 225.9)
    """
    x = np.asarray(x_m, dtype=float)
    _check_in_stroke(x, geometry)
    half = 0.5 * geometry.stroke_m
    v1 = geometry.dead_volume_1_m3 + geometry.area_1_m2 * (half + x)
    v2 = geometry.dead_volume_2_m3 + geometry.area_2_m2 * (half - x)
    return v1, v2


def chamber_pressures_from_air_masses(
    m1_kg: float | np.ndarray,
    m2_kg: float | np.ndarray,
    x_m: float | np.ndarray,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> tuple[np.ndarray, np.ndarray]:
    """Absolute chamber pressures from the air masses (eq. 6).

    Parameters
    ----------
    m1_kg, m2_kg : float or ndarray
        Air masses in chambers 1 and 2.
    x_m : float or ndarray
        Piston position [m].
    geometry : CylinderGeometry, optional

    Returns
    -------
    P1_Pa, P2_Pa : ndarray
    """
    v1, v2 = chamber_volumes_m3(x_m, geometry)
    rt = geometry.gas_constant_J_per_kg_K * geometry.temperature_K
    return np.asarray(m1_kg, float) * rt / v1, np.asarray(m2_kg, float) * rt / v2


def air_masses_kg(
    p1_pa: float | np.ndarray,
    p2_pa: float | np.ndarray,
    x_m: float | np.ndarray,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> tuple[np.ndarray, np.ndarray]:
    """Air masses ``(m1, m2)`` that give pressures ``(P1, P2)`` at ``x`` (eq. 6 inverted)."""
    v1, v2 = chamber_volumes_m3(x_m, geometry)
    rt = geometry.gas_constant_J_per_kg_K * geometry.temperature_K
    return np.asarray(p1_pa, float) * v1 / rt, np.asarray(p2_pa, float) * v2 / rt


def piston_force_N(
    p1_pa: float | np.ndarray,
    p2_pa: float | np.ndarray,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> np.ndarray:
    """Net pneumatic piston force ``F_p = P1 A1 - P2 A2 - Pa Ar`` (eq. 4).

    Parameters
    ----------
    p1_pa, p2_pa : float or ndarray
        Absolute chamber pressures [Pa].
    geometry : CylinderGeometry, optional

    Returns
    -------
    ndarray
        Force [N], positive in the ``+x`` direction.

    Examples
    --------
    >>> # Ambient on both sides: only the 1e-6 m^2 area mismatch of Table 1 remains.
    >>> round(float(piston_force_N(0.96e5, 0.96e5)), 3)
    -0.096
    """
    g = geometry
    return (
        np.asarray(p1_pa, float) * g.area_1_m2
        - np.asarray(p2_pa, float) * g.area_2_m2
        - g.ambient_pressure_Pa * g.rod_area_m2
    )


def stiffness_from_pressures(
    p1_pa: float | np.ndarray,
    p2_pa: float | np.ndarray,
    x_m: float | np.ndarray,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> np.ndarray:
    """Pneumatic stiffness ``k = P1 A1^2 / V1 + P2 A2^2 / V2`` (eq. 7).

    This is ``-dF_p/dx`` with the air masses held fixed (closed valves,
    isothermal), evaluated at the current pressures and position.

    Parameters
    ----------
    p1_pa, p2_pa : float or ndarray
        Absolute chamber pressures [Pa].
    x_m : float or ndarray
        Piston position from mid-stroke [m].
    geometry : CylinderGeometry, optional

    Returns
    -------
    ndarray
        Stiffness [N/m].

    Examples
    --------
    >>> round(float(stiffness_from_pressures(4e5, 4e5, 0.0)))
    11595
    """
    v1, v2 = chamber_volumes_m3(x_m, geometry)
    g = geometry
    return (
        np.asarray(p1_pa, float) * g.area_1_m2**2 / v1
        + np.asarray(p2_pa, float) * g.area_2_m2**2 / v2
    )


def stiffness_equilibrium_from_air_masses(
    m1_kg: float, m2_kg: float, geometry: CylinderGeometry = TABLE1_GEOMETRY
) -> float:
    """Stiffness equilibrium ``x_e`` (``F_p = 0``) for fixed air masses (eq. 8, full form).

    Parameters
    ----------
    m1_kg, m2_kg : float
        Air masses in chambers 1 and 2 (positive).
    geometry : CylinderGeometry, optional

    Returns
    -------
    float
        ``x_e`` [m] from mid-stroke.

    Raises
    ------
    ValueError
        If the force balance lies outside the stroke (the piston would rest
        on an end stop), or the masses are not positive.
    """
    if m1_kg <= 0.0 or m2_kg <= 0.0:
        raise ValueError("air masses must be positive")
    g = geometry
    rt = g.gas_constant_J_per_kg_K * g.temperature_K
    n1, n2 = m1_kg * rt, m2_kg * rt
    half = 0.5 * g.stroke_m
    a = g.dead_volume_1_m3 / g.area_1_m2 + half
    b = g.dead_volume_2_m3 / g.area_2_m2 + half
    par = g.ambient_pressure_Pa * g.rod_area_m2
    # Multiply the inferred eq. 8 by Pa Ar and expand:
    #   -Pa Ar x^2 + (Pa Ar (b - a) + n1 + n2) x + (Pa Ar a b - n1 b + n2 a) = 0
    qa = -par
    qb = par * (b - a) + n1 + n2
    qc = par * a * b - n1 * b + n2 * a
    if qa == 0.0:
        roots = [-qc / qb]
    else:
        disc = qb * qb - 4.0 * qa * qc
        # disc > 0 always: the force is strictly monotone on (-a, b) and
        # changes sign there, so a real root exists.
        sq = np.sqrt(disc)
        # Citardauq form avoids cancellation, since |qa| is tiny against qb.
        r1 = (-qb - np.copysign(sq, qb)) / (2.0 * qa)
        r2 = qc / (qa * r1)
        roots = [r1, r2]
    inside = [float(r) for r in roots if -a < r < b]
    x_e = inside[0]
    if abs(x_e) > half:
        raise ValueError(f"stiffness equilibrium {x_e:.4f} m lies outside the stroke")
    return x_e


def stiffness_equilibrium_m(
    p1_pa: float, p2_pa: float, x_m: float, geometry: CylinderGeometry = TABLE1_GEOMETRY
) -> float:
    """Stiffness equilibrium from measured pressures at the current position.

    The air masses implied by ``(P1, P2)`` at ``x`` (eq. 6) are held fixed and
    the position where ``F_p`` vanishes is returned (eq. 8, full form).

    Parameters
    ----------
    p1_pa, p2_pa : float
        Absolute chamber pressures [Pa] measured at ``x_m``.
    x_m : float
        Current piston position [m].
    geometry : CylinderGeometry, optional

    Returns
    -------
    float
        ``x_e`` [m].

    Examples
    --------
    >>> p1, p2 = chamber_pressures_for(10e3, 0.02)
    >>> round(stiffness_equilibrium_m(float(p1), float(p2), 0.02), 12)
    0.02
    """
    m1, m2 = air_masses_kg(p1_pa, p2_pa, x_m, geometry)
    return stiffness_equilibrium_from_air_masses(float(m1), float(m2), geometry)


def chamber_pressures_for(
    k_N_per_m: float, x_e_m: float, geometry: CylinderGeometry = TABLE1_GEOMETRY
) -> tuple[float, float]:
    """Absolute pressures that place the stiffness equilibrium at ``x_e`` with stiffness ``k``.

    Solves the two linear conditions at ``x = x_e``::

        P1 A1 - P2 A2 = Pa Ar                 (F_p = 0, eq. 4)
        P1 A1^2/V1 + P2 A2^2/V2 = k           (eq. 7)

    Parameters
    ----------
    k_N_per_m : float
        Desired pneumatic stiffness at ``x_e``.
    x_e_m : float
        Desired stiffness equilibrium from mid-stroke [m].
    geometry : CylinderGeometry, optional

    Returns
    -------
    P1_Pa, P2_Pa : float

    Raises
    ------
    ValueError
        If the stiffness is too low to be produced with positive absolute
        pressures. Note that with valves exhausting to ambient, pressures
        below ``Pa`` are not reachable either; the caller checks the supply
        and ambient limits of its valves.

    Examples
    --------
    >>> p1, p2 = chamber_pressures_for(10e3, 0.0)
    >>> round(p1 / 1e5, 3), round(p2 / 1e5, 3)
    (3.323, 3.591)
    """
    g = geometry
    v1, v2 = chamber_volumes_m3(x_e_m, g)
    v1, v2 = float(v1), float(v2)
    par = g.ambient_pressure_Pa * g.rod_area_m2
    # Substitute P1 = (Pa Ar + P2 A2)/A1 from the force balance into eq. 7.
    p2 = (k_N_per_m - par * g.area_1_m2 / v1) / (g.area_2_m2 * (g.area_1_m2 / v1 + g.area_2_m2 / v2))
    p1 = (par + p2 * g.area_2_m2) / g.area_1_m2
    if p2 <= 0.0 or p1 <= 0.0:
        raise ValueError(f"stiffness {k_N_per_m} N/m is too low to realise at x_e = {x_e_m} m")
    return float(p1), float(p2)
