"""Zero-order Takagi-Sugeno-Kang schedule of the OFAC gains over frequency bands (seed 000, sec. 4-3).

One input, the movement frequency ``w`` [rad/s]; one trapezoidal membership
function per band (slow, normal, fast); two outputs, ``alpha`` and ``beta``,
whose rule consequents are constants. The output is the weighted average
``sum(mu_i z_i) / sum(mu_i)`` (digest 000.3, inferred).

Neighbouring trapezoids cross at the band edge ``e`` with value 0.5 and ramp
linearly over ``[e - h, e + h]``; they sum to one everywhere, so at most two
rules are active at any frequency and the output there is a convex
combination of their gains. Below the first band and above the last the
outer shoulders stay at one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TskSchedule", "BAND_NAMES"]

#: Rule names for one, two or three bands.
BAND_NAMES = {1: ("all",), 2: ("slow", "fast"), 3: ("slow", "normal", "fast")}


@dataclass(frozen=True)
class TskSchedule:
    """Trapezoidal memberships over bands and constant rule outputs.

    Parameters
    ----------
    edges_rad_s : tuple of float
        Band edges ``(w_0, w_1, ..., w_n)``, strictly increasing; band ``i``
        is ``[w_i, w_{i+1}]``.
    half_widths_rad_s : tuple of float
        Half-width ``h`` of the transition at each inner edge (``n - 1``
        values), each at most half of either neighbouring band.
    alpha, beta : tuple of float
        Rule consequents, one per band.

    Examples
    --------
    >>> s = TskSchedule((0.0, 4.0, 10.0), (0.5,), (1.01, 0.99), (0.001, 0.002))
    >>> s.gains(2.0), s.gains(4.0)
    ((1.01, 0.001), (1.0, 0.0015))
    """

    edges_rad_s: tuple[float, ...]
    half_widths_rad_s: tuple[float, ...]
    alpha: tuple[float, ...]
    beta: tuple[float, ...]

    def __post_init__(self) -> None:
        e = self.edges_rad_s
        n = len(e) - 1
        if n < 1 or any(not math.isfinite(v) for v in e) or any(b <= a for a, b in zip(e, e[1:])):
            raise ValueError(f"band edges must be finite and strictly increasing, got {e}")
        if len(self.alpha) != n or len(self.beta) != n or len(self.half_widths_rad_s) != n - 1:
            raise ValueError("need one alpha and beta per band and one half-width per inner edge")
        for i, h in enumerate(self.half_widths_rad_s):
            room = min(e[i + 1] - e[i], e[i + 2] - e[i + 1]) / 2.0
            if not (0.0 < h <= room * (1 + 1e-12)):
                raise ValueError(f"transition half-width {h} at {e[i + 1]} rad/s must be in (0, {room}]")

    @property
    def n_rules(self) -> int:
        return len(self.alpha)

    def support(self, i: int) -> tuple[float, float]:
        """Frequencies where rule ``i`` has a non-zero membership (clipped to the design range)."""
        e, h = self.edges_rad_s, self.half_widths_rad_s
        lo = e[0] if i == 0 else e[i] - h[i - 1]
        hi = e[-1] if i == self.n_rules - 1 else e[i + 1] + h[i]
        return lo, hi

    def memberships(self, w_rad_s) -> np.ndarray:
        """Membership degrees, shape ``(n_rules,) + shape(w)``."""
        w = np.asarray(w_rad_s, dtype=float)
        e, h = self.edges_rad_s, self.half_widths_rad_s
        # Cumulative "above edge j" ramps: mu_i = up_i - up_{i+1}.
        ups = [np.ones_like(w)]
        for j, hj in enumerate(h):
            ups.append(np.clip((w - (e[j + 1] - hj)) / (2.0 * hj), 0.0, 1.0))
        ups.append(np.zeros_like(w))
        return np.stack([ups[i] - ups[i + 1] for i in range(self.n_rules)])

    def evaluate(self, w_rad_s) -> tuple[np.ndarray, np.ndarray]:
        """``(alpha(w), beta(w))`` as arrays (weighted average of the rules)."""
        mu = self.memberships(w_rad_s)
        total = mu.sum(axis=0)
        a = np.tensordot(np.asarray(self.alpha), mu, axes=1) / total
        b = np.tensordot(np.asarray(self.beta), mu, axes=1) / total
        return a, b

    def gains(self, w_rad_s: float) -> tuple[float, float]:
        """``(alpha, beta)`` at one frequency: plain floats, no array work (per-sample use)."""
        e, h = self.edges_rad_s, self.half_widths_rad_s
        for j, hj in enumerate(h):
            edge = e[j + 1]
            if w_rad_s < edge - hj:
                return self.alpha[j], self.beta[j]
            if w_rad_s <= edge + hj:
                up = (w_rad_s - (edge - hj)) / (2.0 * hj)
                return (
                    self.alpha[j] + up * (self.alpha[j + 1] - self.alpha[j]),
                    self.beta[j] + up * (self.beta[j + 1] - self.beta[j]),
                )
        return self.alpha[-1], self.beta[-1]

    @classmethod
    def from_dict(cls, d: dict) -> "TskSchedule":
        """Rebuild a schedule from :meth:`as_dict` (e.g. the ``membership`` of a stored design).

        Raises
        ------
        ValueError
            If a key is missing or the values do not form a valid schedule.

        Examples
        --------
        >>> s = TskSchedule((0.0, 4.0, 10.0), (0.5,), (1.01, 0.99), (0.001, 0.002))
        >>> TskSchedule.from_dict(s.as_dict()) == s
        True
        """
        try:
            return cls(
                tuple(float(e) for e in d["edges_rad_s"]),
                tuple(float(h) for h in d["transition_half_widths_rad_s"]),
                tuple(float(r["alpha"]) for r in d["rules"]),
                tuple(float(r["beta"]) for r in d["rules"]),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a TSK schedule: missing or malformed {exc}") from None

    def as_dict(self) -> dict:
        names = BAND_NAMES.get(self.n_rules, tuple(f"band{i}" for i in range(self.n_rules)))
        return {
            "edges_rad_s": list(self.edges_rad_s),
            "transition_half_widths_rad_s": list(self.half_widths_rad_s),
            "membership": "trapezoid",
            "rules": [
                {"name": names[i], "alpha": self.alpha[i], "beta": self.beta[i], "support_rad_s": list(self.support(i))}
                for i in range(self.n_rules)
            ],
        }
