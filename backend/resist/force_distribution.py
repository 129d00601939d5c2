"""Cable-force distribution of seed 001 (eqs. 26-40): exact solver and the paper's 8 steps.

The problem, per control sample, with the bounds of eq. 28::

    minimise  J = 1/2 ||f||^2                       (eq. 26)
    s.t.      lo <= f <= hi                         (eq. 29, always)
              B f = tau_d                           (eq. 30, when it can be met)

and, when no f in the box meets the equality, the paper's priority: the bounds
hold and ``J' = 1/2 ||B f - tau_d||^2`` (eq. 40) is minimal. Among the
minimisers of J' (all have the same B f, the projection of tau_d onto the
polygon ``{B f : lo <= f <= hi}``) J is minimal.

:func:`distribute_enumeration` solves this exactly by enumerating the faces
of the box. The optimum lies in the relative interior of one face (each force
free, at ``lo`` or at ``hi``: 3^4 = 81 faces), and on its face it is the
minimum-norm least-squares solution of the equality with the fixed forces
moved to the right-hand side. So the cheapest candidate that is inside the
box, among those that meet the equality (or, if none does, those with the
least residual), is the optimum. All 81 candidates are computed at once with
closed-form 2x2 pseudo-inverses.

:func:`distribute_exact` (:class:`ForceDistributor`, the one the controller
uses) gives the same optimum faster: an exact zonotope test decides whether
tau_d is reachable; if so, the faces with two or more free cables are tried
from the previous sample's optimal face on until one satisfies the KKT
conditions (a certificate of optimality); if not, the nearest point of the
reachable polygon is found edge by edge. Both clip the result into the box, so
the bounds hold to the last bit.

:func:`distribute_paper` is the paper's 8-step enumeration (with the digest's
corrections of eq. 36, and minimum-norm least squares where steps 4-6 are
under-determined). It stops at the first step with an admissible case, so it
can miss the optimum when more forces should sit on their bounds than the
step assumes.

Examples
--------
>>> import numpy as np
>>> B = np.array([[0.1, 0.25, -0.02, -0.4], [0.0, 0.0, 0.07, -0.1]])
>>> lo, hi = force_bounds([0.1] * 4, 0.1, 100.0, 2.0)
>>> r = distribute_exact(B, [-0.5, -0.1], lo, hi)
>>> r.exact, bool(np.all(r.forces_N >= lo) and np.all(r.forces_N <= hi))
(True, True)
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ForceLimits",
    "LimitsError",
    "DistributionResult",
    "force_bounds",
    "ForceDistributor",
    "distribute_exact",
    "distribute_enumeration",
    "distribute_paper",
    "is_feasible",
    "FACE_STATES",
]


class LimitsError(ValueError):
    """Cable-force limits that no force can satisfy."""


@dataclass(frozen=True)
class ForceLimits:
    """f_min, f_max and Delta f_max of Table 4 (defaults), in N.

    Raises
    ------
    LimitsError
        Non-finite values, f_min < 0 (a cable cannot push), f_min >= f_max or
        Delta f_max <= 0.

    Examples
    --------
    >>> ForceLimits(f_min_N=5.0, f_max_N=1.0)
    Traceback (most recent call last):
    ...
    backend.resist.force_distribution.LimitsError: infeasible cable-force limits: F_min = 5 N is above F_max = 1 N
    """

    f_min_N: float = 0.1
    f_max_N: float = 100.0
    df_max_N: float = 2.0

    def __post_init__(self) -> None:
        for name in ("f_min_N", "f_max_N", "df_max_N"):
            if not math.isfinite(getattr(self, name)):
                raise LimitsError(f"cable-force limit {name} must be finite, got {getattr(self, name)!r}")
        if self.f_min_N < 0:
            raise LimitsError(f"F_min = {self.f_min_N:g} N is negative: a cable can only pull")
        if self.f_min_N > self.f_max_N:
            raise LimitsError(f"infeasible cable-force limits: F_min = {self.f_min_N:g} N is above F_max = {self.f_max_N:g} N")
        if self.f_min_N == self.f_max_N:
            raise LimitsError(f"F_min = F_max = {self.f_min_N:g} N leaves the cables no freedom to produce torque")
        if self.df_max_N <= 0:
            raise LimitsError(f"dF_max = {self.df_max_N:g} N must be positive")

    def check_forces(self, forces_N) -> None:
        """Raise :class:`LimitsError` unless all forces are inside ``[f_min, f_max]``."""
        for i, f in enumerate(forces_N):
            if not (self.f_min_N <= f <= self.f_max_N):
                raise LimitsError(f"cable {i + 1} starts at {f:g} N, outside [F_min, F_max] = [{self.f_min_N:g}, {self.f_max_N:g}] N")


@dataclass(frozen=True)
class DistributionResult:
    """One sample's cable forces.

    ``exact`` is True when B f = tau_d was met (to ~1e-9 relative);
    ``residual_Nm`` is ||B f - tau_d||; ``cost`` is J of eq. 26; ``step`` is the
    paper's step that produced the forces (0 for the exact solver).
    """

    forces_N: np.ndarray
    torque_Nm: np.ndarray
    residual_Nm: float
    cost: float
    exact: bool
    step: int = 0


def force_bounds(f_prev_N, f_min_N: float, f_max_N: float, df_max_N: float) -> tuple[np.ndarray, np.ndarray]:
    """lo and hi of eq. 28 for the next sample.

    If the previous forces lie outside ``[f_min, f_max]`` by more than one rate
    step, the rate limit wins (the box is the reachable one nearest the
    limits), so the bounds never cross.
    """
    f = np.asarray(f_prev_N, dtype=float)
    lo = np.maximum(f_min_N, f - df_max_N)
    hi = np.minimum(f_max_N, f + df_max_N)
    # Rounding of f -+ df can allow a step of df plus one ulp: move such bounds inwards.
    lo = np.where(f - lo > df_max_N, np.nextafter(lo, np.inf), lo)
    hi = np.where(hi - f > df_max_N, np.nextafter(hi, -np.inf), hi)
    crossed = lo > hi
    if np.any(crossed):
        lo = np.where(crossed, np.clip(f, f_min_N, f_max_N).clip(f - df_max_N, f + df_max_N), lo)
        hi = np.where(crossed, lo, hi)
    return lo, hi


# Face states: 0 free, 1 at lo, 2 at hi; all 81 faces of the 4-box.
FACE_STATES = np.array(list(itertools.product((0, 1, 2), repeat=4)), dtype=np.int8)
_FREE = (FACE_STATES == 0).astype(float)  # (81, 4)
_LO_HI = np.concatenate([FACE_STATES == 1, FACE_STATES == 2], axis=1).astype(float)  # (81, 8)
_STACK = np.vstack([np.eye(4), np.eye(4)])  # (8, 4): adds the lo and hi parts per force


def _candidates(B: np.ndarray, tau: np.ndarray, lohi: np.ndarray, bsq: np.ndarray):
    """Minimum-norm least-squares candidate on every face: (f (81, 4), B f - tau (81, 2)).

    ``lohi`` is ``[lo, hi]`` (8,), ``bsq`` the (4, 3) columns ``(b0^2, b0 b1, b1^2)``.
    """
    fixed = (_LO_HI * lohi) @ _STACK  # (81, 4) the forces held on a bound, 0 for the free ones
    r = tau - fixed @ B.T  # (81, 2): what the free forces must produce
    abc = _FREE @ bsq  # (81, 3): Gram matrices G = B_F B_F^T as (a, b, c)
    a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]
    det = a * c - b * b
    tr2 = (a + c) ** 2
    # Rank 2: G^-1 = adj(G)/det; rank 1: pinv(G) = G/trace^2 (G = lambda v v^T); rank 0: 0.
    full = det > 1e-12 * tr2
    inv_d = full / np.where(full, det, 1.0)
    rank1 = ~full & (tr2 > 1e-300)
    inv_t = rank1 / np.where(rank1, tr2, 1.0)
    p00 = c * inv_d + a * inv_t
    p01 = b * (inv_t - inv_d)
    p11 = a * inv_d + c * inv_t
    y = np.empty_like(r)
    y[:, 0] = p00 * r[:, 0] + p01 * r[:, 1]
    y[:, 1] = p01 * r[:, 0] + p11 * r[:, 1]
    f = fixed + _FREE * (y @ B)
    return f, f @ B.T - tau


def _admissible_residuals(B, target, lohi, bsq, lo, hi, tol_box):
    f, resid = _candidates(B, target, lohi, bsq)
    outside = np.maximum(lo - f, f - hi).max(axis=1) > tol_box
    return f, np.where(outside, np.inf, (resid * resid).sum(axis=1))


def distribute_enumeration(B, tau_d, lo, hi, rtol: float = 1e-9) -> DistributionResult:
    """Exact cable forces by enumerating all 81 faces of the box (vectorised; the reference).

    Same problem and result as :func:`distribute_exact`, by a different method:
    slower, but with no iteration at all, so the tests use it as a second opinion.

    Parameters
    ----------
    B : array_like, shape (2, 4)
        Cable Jacobian of eq. 9 at this sample.
    tau_d : array_like, shape (2,)
        Commanded joint torques (eq. 24), N m.
    lo, hi : array_like, shape (4,)
        Bounds of eq. 28 (``lo <= hi``).
    rtol : float
        Relative tolerance for "meets the equality" and for the box test.

    Returns
    -------
    DistributionResult

    Raises
    ------
    LimitsError
        ``lo > hi`` somewhere.
    """
    B = np.asarray(B, dtype=float)
    tau = np.asarray(tau_d, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if np.any(lo > hi):
        raise LimitsError("force bounds cross (lo > hi)")
    fscale = max(1.0, float(np.abs(hi).max()))
    tol_box = rtol * fscale
    tol_eq = (rtol * (fscale * float(np.abs(B).sum()) + float(np.abs(tau).max()) + 1e-12)) ** 2

    # Fast path: the unconstrained minimum-norm solution B^+ tau (step 1 of the paper).
    g00, g01, g11 = float(B[0] @ B[0]), float(B[0] @ B[1]), float(B[1] @ B[1])
    det = g00 * g11 - g01 * g01
    if det > 1e-12 * (g00 + g11) ** 2:
        t0, t1 = float(tau[0]), float(tau[1])
        f0 = B[0] * ((g11 * t0 - g01 * t1) / det) + B[1] * ((g00 * t1 - g01 * t0) / det)
        if float(np.maximum(lo - f0, f0 - hi).max()) <= tol_box:
            return _result(B, tau, np.clip(f0, lo, hi), True, 0)

    lohi = np.concatenate([lo, hi])
    bsq = np.stack([B[0] * B[0], B[0] * B[1], B[1] * B[1]], axis=1)
    f, res2 = _admissible_residuals(B, tau, lohi, bsq, lo, hi, tol_box)
    i = int(np.argmin(res2))
    exact = bool(res2[i] <= tol_eq)
    if not exact:
        # Infeasible: B f* is the unique projection of tau onto the reachable polygon and the
        # best face reaches it; minimise J among all the faces that reach it.
        f, res2 = _admissible_residuals(B, f[i] @ B.T, lohi, bsq, lo, hi, tol_box)
    cost = np.where(res2 <= tol_eq, (f * f).sum(axis=1), np.inf)
    j = int(np.argmin(cost))
    return _result(B, tau, np.clip(f[j], lo, hi), exact, 0)


def _result(B, tau, f, exact: bool, step: int) -> DistributionResult:
    torque = B @ f
    return DistributionResult(
        forces_N=f,
        torque_Nm=torque,
        residual_Nm=float(np.hypot(*(torque - tau))),
        cost=0.5 * float(f @ f),
        exact=exact,
        step=step,
    )


def is_feasible(B, tau_d, lo, hi, rtol: float = 1e-9) -> bool:
    """Whether some f in ``[lo, hi]`` meets ``B f = tau_d`` (independent check by support functions).

    The reachable torques form a zonotope (centre ``B (lo + hi) / 2``, generators
    ``B_i (hi_i - lo_i) / 2``); a point is inside when, along the normal of every
    generator, it is no farther from the centre than the zonotope's support.
    """
    B = np.asarray(B, dtype=float)
    tau = np.asarray(tau_d, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = B @ ((lo + hi) / 2.0)
    gens = B * ((hi - lo) / 2.0)  # (2, 4) columns are generators
    d = tau - centre
    scale = rtol * (1.0 + float(np.abs(B).sum(axis=1).max() * np.abs(hi).max()) + float(np.abs(tau).max()))
    norms = np.hypot(gens[0], gens[1])
    if not np.any(norms > 0):
        return bool(np.hypot(*d) <= scale)
    normals = [np.array([-gens[1, i], gens[0, i]]) / norms[i] for i in range(4) if norms[i] > 0]
    for n in normals:
        if abs(n @ d) > np.abs(n @ gens).sum() + scale:
            return False
    # If all generators are parallel the zonotope is a segment: also bound along it.
    rank = np.linalg.matrix_rank(gens, tol=1e-12 * norms.max())
    if rank == 1:
        u = gens[:, int(np.argmax(norms))] / norms.max()
        if abs(u @ d) > np.abs(u @ gens).sum() + scale:
            return False
    return True


# -- the fast exact solver (pure floats) ---------------------------------------------------

# Faces with at least 2 free cables (1 + 8 + 24 = 33), as state tuples (0 free, -1 lo, +1 hi),
# and for each the others ordered by how many cables change state (warm start).
_FACES2 = [tuple(int(v) for v in st) for st in itertools.product((0, -1, 1), repeat=4) if sum(1 for v in st if v == 0) >= 2]
_FACE_ORDER = [
    sorted(range(len(_FACES2)), key=lambda j, i=i: (sum(x != y for x, y in zip(_FACES2[i], _FACES2[j])), j))
    for i in range(len(_FACES2))
]


class ForceDistributor:
    """Exact cable-force distribution for one robot, fast enough for every control sample.

    Feasible case (tau_d reachable inside the box, decided exactly by the
    zonotope test of :func:`is_feasible`): for a face of the box (each cable
    free, on lo or on hi) with at least two independent free cables, the
    equality fixes the multiplier nu (2 unknowns, 2 equations) and the free
    forces ``B_F^T nu``. The face is optimal iff its KKT conditions hold (free
    forces inside their bounds, ``B_i^T nu <= lo_i`` for a cable on lo and
    ``>= hi_i`` on hi), and for a generic problem exactly one face passes. The
    33 such faces are tried starting from the previous sample's optimal face
    and its neighbours (warm start), so usually the first try succeeds.

    Infeasible case: the bounds hold and B f is the projection of tau_d onto
    the reachable polygon (a zonotope); the nearest edge fixes every cable not
    parallel to it at a bound, and the parallel ones share the rest with the
    least norm (a one-dimensional problem, solved at its breakpoints).

    Anything degenerate (rank-deficient B, tau_d exactly on an edge) falls back to
    :func:`distribute_enumeration`. ``fallbacks`` counts those.

    Examples
    --------
    >>> d = ForceDistributor()
    >>> B = [0.085, 0.256, -0.019, -0.385, 0.0, 0.0, 0.069, -0.104]
    >>> f, exact, _ = d.solve(B, -0.5, -0.1, [0.1] * 4, [2.1] * 4)
    >>> exact, all(0.1 <= v <= 2.1 for v in f)
    (True, True)
    """

    def __init__(self, rtol: float = 1e-10):
        self.rtol = rtol
        self.face = 0  # index into _FACES2 of the last optimal face (0: all cables free)
        self.fallbacks = 0
        self.faces_tried = 0

    def reset(self) -> None:
        """Forget the warm start."""
        self.face = 0

    def solve(self, B, tau0: float, tau1: float, lo, hi):
        """Forces for one sample.

        Parameters
        ----------
        B : sequence of 8 floats
            The Jacobian row by row: ``B11 B12 B13 B14 B21 B22 B23 B24``.
        tau0, tau1 : float
            Commanded hip and knee torques.
        lo, hi : sequences of 4 floats
            Bounds of eq. 28.

        Returns
        -------
        (list of 4 floats, bool, float)
            Forces (inside ``[lo, hi]`` exactly), whether ``B f = tau_d`` was
            met, and the residual ``||B f - tau_d||`` in N m.
        """
        b0, b1 = B[0:4], B[4:8]
        fscale = 1.0
        for v in hi:
            if abs(v) > fscale:
                fscale = abs(v)
        bscale = sum(abs(v) for v in B)
        tol_eq = self.rtol * (fscale * bscale + abs(tau0) + abs(tau1) + 1e-12)
        inside = _zonotope_margin(b0, b1, tau0, tau1, lo, hi) >= -tol_eq
        if inside:
            f = self._faces(b0, b1, tau0, tau1, lo, hi, self.rtol * fscale)
            if f is None:
                f = self._fallback(B, tau0, tau1, lo, hi)
        else:
            f = _project_to_zonotope(b0, b1, tau0, tau1, lo, hi)
            if f is None:
                f = self._fallback(B, tau0, tau1, lo, hi)
        f = [min(max(f[i], lo[i]), hi[i]) for i in range(4)]
        e0 = b0[0] * f[0] + b0[1] * f[1] + b0[2] * f[2] + b0[3] * f[3] - tau0
        e1 = b1[0] * f[0] + b1[1] * f[1] + b1[2] * f[2] + b1[3] * f[3] - tau1
        res = math.hypot(e0, e1)
        return f, bool(inside and res <= 10.0 * tol_eq), res

    def _fallback(self, B, tau0, tau1, lo, hi):
        self.fallbacks += 1
        r = distribute_enumeration(np.array(B, dtype=float).reshape(2, 4), [tau0, tau1], np.array(lo, float), np.array(hi, float))
        return [float(v) for v in r.forces_N]

    def _faces(self, b0, b1, t0, t1, lo, hi, tol_box):
        """Try the faces with at least 2 free cables, the last optimal one and its
        neighbours first; the first whose KKT conditions hold is the optimum."""
        for k in _FACE_ORDER[self.face]:
            state = _FACES2[k]
            r0, r1 = t0, t1
            a = b = c = 0.0
            for i in range(4):
                s = state[i]
                if s == 0:
                    a += b0[i] * b0[i]
                    b += b0[i] * b1[i]
                    c += b1[i] * b1[i]
                else:
                    f = lo[i] if s < 0 else hi[i]
                    r0 -= b0[i] * f
                    r1 -= b1[i] * f
            det = a * c - b * b
            if not det > 1e-12 * (a + c) ** 2:
                continue
            n0 = (c * r0 - b * r1) / det
            n1 = (a * r1 - b * r0) / det
            # KKT: free cables take B_i^T nu inside their bounds; a cable on lo (hi) has
            # B_i^T nu <= lo (>= hi), i.e. a multiplier of the right sign.
            ok = True
            for i in range(4):
                z = b0[i] * n0 + b1[i] * n1
                s = state[i]
                if (s == 0 and (z < lo[i] - tol_box or z > hi[i] + tol_box)) or (s < 0 and z > lo[i] + tol_box) or (
                    s > 0 and z < hi[i] - tol_box
                ):
                    ok = False
                    break
            if ok:
                self.face = k
                self.faces_tried += 1
                return [
                    (b0[i] * n0 + b1[i] * n1) if state[i] == 0 else (lo[i] if state[i] < 0 else hi[i]) for i in range(4)
                ]
            self.faces_tried += 1
        return None


def _zonotope_margin(b0, b1, t0, t1, lo, hi) -> float:
    """How far tau lies inside the reachable polygon (negative: outside), N m."""
    c0 = c1 = 0.0
    g = []
    for i in range(4):
        m, h = 0.5 * (lo[i] + hi[i]), 0.5 * (hi[i] - lo[i])
        c0 += b0[i] * m
        c1 += b1[i] * m
        g.append((b0[i] * h, b1[i] * h))
    d0, d1 = t0 - c0, t1 - c1
    margin = math.inf
    any_gen = False
    for gx, gy in g:
        n = math.hypot(gx, gy)
        if n <= 1e-300:
            continue
        any_gen = True
        nx, ny = -gy / n, gx / n
        support = sum(abs(nx * hx + ny * hy) for hx, hy in g)
        margin = min(margin, support - abs(nx * d0 + ny * d1))
    if not any_gen:
        return -math.hypot(d0, d1)
    return margin


def _project_to_zonotope(b0, b1, t0, t1, lo, hi):
    """Forces of the least-norm point of the reachable polygon nearest to tau, or None.

    The polygon is the zonotope ``c + sum_j s_j h_j`` (|s_j| <= 1, h_j the half
    generators ``B_j (hi_j - lo_j) / 2``). Its edges are normal to one generator
    direction: along the outward normal n every generator not parallel to it sits
    at the end ``sign(n . h_j)``, the parallel ones span the edge.
    """
    c0 = c1 = 0.0
    hx, hy, hn = [0.0] * 4, [0.0] * 4, [0.0] * 4
    for j in range(4):
        m, h = 0.5 * (lo[j] + hi[j]), 0.5 * (hi[j] - lo[j])
        c0 += b0[j] * m
        c1 += b1[j] * m
        hx[j], hy[j] = b0[j] * h, b1[j] * h
        hn[j] = math.hypot(hx[j], hy[j])
    d0, d1 = t0 - c0, t1 - c1
    best = None
    for i in range(4):
        if hn[i] <= 1e-300:
            continue
        ux, uy = hx[i] / hn[i], hy[i] / hn[i]
        nx, ny = -uy, ux
        s0 = s1 = length = 0.0
        sides = [0.0] * 4
        for j in range(4):
            if hn[j] <= 1e-300:
                continue
            dot = nx * hx[j] + ny * hy[j]
            if abs(dot) <= 1e-12 * hn[j]:
                length += hn[j]  # parallel: spans the edge
            elif dot > 0:
                s0 += hx[j]
                s1 += hy[j]
                sides[j] = 1.0
            else:
                s0 -= hx[j]
                s1 -= hy[j]
                sides[j] = -1.0
        for sign in (1.0, -1.0):
            e0, e1 = d0 - sign * s0, d1 - sign * s1  # tau relative to the edge's middle
            t = min(max(ux * e0 + uy * e1, -length), length)
            dist = math.hypot(e0 - t * ux, e1 - t * uy)
            if best is None or dist < best[0]:
                best = (dist, i, sign, [sign * v for v in sides], t, ux, uy)
    if best is None:
        return None
    _, i, sign, sides, t, ux, uy = best
    f = [0.0] * 4
    par = []
    for j in range(4):
        if sides[j] > 0:
            f[j] = hi[j]
        elif sides[j] < 0:
            f[j] = lo[j]
        elif hn[j] <= 1e-300:
            f[j] = lo[j]
        else:
            par.append(j)
    if par:
        # The parallel cables produce coordinate s along u: sum_k a_k f_k = s.
        a = [ux * b0[j] + uy * b1[j] for j in par]
        mid = sum(a[k] * 0.5 * (lo[j] + hi[j]) for k, j in enumerate(par))
        target = mid + t  # t: position along the edge from its middle
        vals = _least_norm_on_line(a, [lo[j] for j in par], [hi[j] for j in par], target)
        for k, j in enumerate(par):
            f[j] = vals[k]
    return f


def _least_norm_on_line(a, lo, hi, s):
    """min sum x_k^2 s.t. sum a_k x_k = s, lo <= x <= hi (x_k = clip(lam a_k)); exact at breakpoints."""
    def total(lam):
        return sum(ak * min(max(lam * ak, l), h) for ak, l, h in zip(a, lo, hi))

    pts = sorted({v / ak for ak, l, h in zip(a, lo, hi) if ak != 0.0 for v in (l, h)})
    if not pts:
        return list(lo)
    # total(lam) is non-decreasing and piecewise linear: find the piece that reaches s.
    vals = [total(p) for p in pts]
    if s <= vals[0]:
        lam = pts[0]
    elif s >= vals[-1]:
        lam = pts[-1]
    else:
        lam = pts[-1]
        for k in range(1, len(pts)):
            if vals[k] >= s:
                p0, p1, v0, v1 = pts[k - 1], pts[k], vals[k - 1], vals[k]
                lam = p1 if v1 == v0 else p0 + (s - v0) * (p1 - p0) / (v1 - v0)
                break
    return [min(max(lam * ak, l), h) for ak, l, h in zip(a, lo, hi)]


def distribute_exact(B, tau_d, lo, hi, distributor: ForceDistributor | None = None) -> DistributionResult:
    """Exact cable forces: min 1/2||f||^2, bounds always, B f = tau_d or else least squares.

    Parameters
    ----------
    B : array_like, shape (2, 4)
        Cable Jacobian of eq. 9 at this sample.
    tau_d : array_like, shape (2,)
        Commanded joint torques (eq. 24), N m.
    lo, hi : array_like, shape (4,)
        Bounds of eq. 28 (``lo <= hi``).
    distributor : ForceDistributor, optional
        Keeps the warm start between calls.

    Returns
    -------
    DistributionResult

    Raises
    ------
    LimitsError
        ``lo > hi`` somewhere.
    """
    Bm = np.asarray(B, dtype=float)
    lo_l = [float(v) for v in np.asarray(lo, dtype=float)]
    hi_l = [float(v) for v in np.asarray(hi, dtype=float)]
    if any(l > h for l, h in zip(lo_l, hi_l)):
        raise LimitsError("force bounds cross (lo > hi)")
    tau = np.asarray(tau_d, dtype=float)
    d = distributor or ForceDistributor()
    f, exact, _ = d.solve([float(v) for v in Bm.reshape(-1)], float(tau[0]), float(tau[1]), lo_l, hi_l)
    return _result(Bm, tau, np.array(f), exact, 0)


# -- the paper's 8 steps ---------------------------------------------------------------------

def _solve_pair(b0, b1, r0, r1, i1, i2):
    """f_i1, f_i2 of eq. 32 (D' f = r with D' of eq. 31, inverse of eq. 34), or None if D' is singular."""
    det = b0[i1] * b1[i2] - b0[i2] * b1[i1]
    scale = max(abs(b0[i1]), abs(b0[i2]), abs(b1[i1]), abs(b1[i2]), 1e-300)
    if abs(det) < 1e-12 * scale * scale:
        return None
    return (b1[i2] * r0 - b0[i2] * r1) / det, (-b1[i1] * r0 + b0[i1] * r1) / det


def _min_norm(b0, b1, r0, r1, free):
    """Minimum-norm least-squares solution of B[:, free] x = r (closed-form 2x2 pseudo-inverse)."""
    a = sum(b0[i] * b0[i] for i in free)
    b = sum(b0[i] * b1[i] for i in free)
    c = sum(b1[i] * b1[i] for i in free)
    det = a * c - b * b
    tr = a + c
    if det > 1e-12 * tr * tr:
        n0, n1 = (c * r0 - b * r1) / det, (a * r1 - b * r0) / det
    elif tr > 1e-300:  # rank 1: pinv(G) = G / trace^2
        n0, n1 = (a * r0 + b * r1) / (tr * tr), (b * r0 + c * r1) / (tr * tr)
    else:
        return [0.0] * len(free)
    return [b0[i] * n0 + b1[i] * n1 for i in free]


def distribute_paper(B, tau_d, lo, hi, rtol: float = 1e-9) -> DistributionResult:
    """The paper's 8-step enumeration (seed 001, section "cable forces").

    Steps 1-3 minimise J with 0, 1 and 2 forces on a bound (eqs. 32-39, with the
    digest's correction of eq. 36; step 1-2 candidates are the minimum-norm
    solutions, which is what eq. 39 computes; a case whose D' (eq. 31) is
    singular for every partition is skipped); steps 4-8 minimise J' of eq. 40
    with 0, 1, 2, 3 and 4 forces on a bound (minimum-norm least squares where
    under-determined). Each step keeps its admissible cases (eq. 29) and takes
    the cheapest; the search stops at the first step that has one. The forces
    are clipped into the box like the exact solver's.
    """
    Bm = np.asarray(B, dtype=float)
    tau = np.asarray(tau_d, dtype=float)
    b0, b1 = [float(v) for v in Bm[0]], [float(v) for v in Bm[1]]
    t0, t1 = float(tau[0]), float(tau[1])
    lo_l = [float(v) for v in np.asarray(lo, dtype=float)]
    hi_l = [float(v) for v in np.asarray(hi, dtype=float)]
    tol = rtol * max(1.0, max(abs(v) for v in hi_l))
    bounds = (lo_l, hi_l)

    def admissible(f):
        return all(lo_l[i] - tol <= f[i] <= hi_l[i] + tol for i in range(4))

    def cases(n_fixed):
        for fixed in itertools.combinations(range(4), n_fixed):
            free = [i for i in range(4) if i not in fixed]
            for sides in itertools.product((0, 1), repeat=n_fixed):
                f = [0.0] * 4
                r0, r1 = t0, t1
                for i, side in zip(fixed, sides):
                    f[i] = bounds[side][i]
                    r0 -= b0[i] * f[i]
                    r1 -= b1[i] * f[i]
                yield f, free, r0, r1

    def finish(f, exact, step):
        fc = np.clip(np.array(f), np.array(lo_l), np.array(hi_l))
        return _result(Bm, tau, fc, exact, step)

    # Steps 1-3: J of eq. 26 with the equality met.
    for step, n_fixed in ((1, 0), (2, 1), (3, 2)):
        best = None
        for f, free, r0, r1 in cases(n_fixed):
            if len(free) == 2:
                sol = _solve_pair(b0, b1, r0, r1, free[0], free[1])
                if sol is None:
                    continue
                f[free[0]], f[free[1]] = sol
            else:
                if not any(_solve_pair(b0, b1, r0, r1, p, q) is not None for p, q in itertools.combinations(free, 2)):
                    continue
                for i, v in zip(free, _min_norm(b0, b1, r0, r1, free)):
                    f[i] = v
            if admissible(f):
                j = 0.5 * sum(v * v for v in f)
                if best is None or j < best[0]:
                    best = (j, f)
        if best is not None:
            return finish(best[1], True, step)

    # Steps 4-8: J' of eq. 40, 0..4 forces on a bound.
    for step, n_fixed in ((4, 0), (5, 1), (6, 2), (7, 3), (8, 4)):
        best = None
        for f, free, r0, r1 in cases(n_fixed):
            if free:
                for i, v in zip(free, _min_norm(b0, b1, r0, r1, free)):
                    f[i] = v
            if admissible(f):
                e0 = sum(b0[i] * f[i] for i in range(4)) - t0
                e1 = sum(b1[i] * f[i] for i in range(4)) - t1
                jp = 0.5 * (e0 * e0 + e1 * e1)
                if best is None or jp < best[0]:
                    best = (jp, f)
        if best is not None:
            return finish(best[1], False, step)
    raise AssertionError("step 8 always has admissible cases")
