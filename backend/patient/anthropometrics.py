"""Leg segment lengths, masses and centre-of-mass ratios from height and mass.

Source: D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th
ed., Wiley 2009, Table 4.1 (segment mass / total body mass, segment length /
height, centre of mass / segment length from the proximal end):

=======  ===========  ============  ===============
segment  mass / M     length / H    CoM / length
=======  ===========  ============  ===============
thigh    0.100        0.245         0.433
shank    0.0465       0.246         0.433
foot     0.0145       0.152         0.50
=======  ===========  ============  ===============

Thigh: greater trochanter to knee joint (0.530 H - 0.285 H); shank: knee to
ankle (0.285 H - 0.039 H); foot: heel to toe tip.  Pure computation.
"""

from __future__ import annotations

__all__ = ["WINTER_2009", "SOURCE", "estimate_segments"]

SOURCE = "Winter 2009"

WINTER_2009 = {
    "thigh": {"mass_fraction": 0.100, "length_fraction": 0.245, "com_ratio": 0.433},
    "shank": {"mass_fraction": 0.0465, "length_fraction": 0.246, "com_ratio": 0.433},
    "foot": {"mass_fraction": 0.0145, "length_fraction": 0.152, "com_ratio": 0.50},
}


def estimate_segments(*, height_m: float, mass_kg: float) -> dict[str, dict[str, float]]:
    """Segment parameters of one leg.

    Examples
    --------
    >>> s = estimate_segments(height_m=1.80, mass_kg=80.0)
    >>> round(s["thigh"]["length_m"], 3), round(s["thigh"]["mass_kg"], 1)
    (0.441, 8.0)
    """
    return {
        name: {
            "length_m": round(row["length_fraction"] * height_m, 4),
            "mass_kg": round(row["mass_fraction"] * mass_kg, 3),
            "com_ratio": row["com_ratio"],
        }
        for name, row in WINTER_2009.items()
    }
