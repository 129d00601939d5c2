"""The impedance law of seed 001 (eqs. 21-25) and the three training modes as its settings.

Eq. 21 asks of the cable torque ``B f`` (all matrices diagonal but M)::

    beta B f = (I - alpha)(M_d w~' + C_d w~ + K_d th~) + s alpha K_tau tau_p_hat

with ``th~ = theta_d - theta``, ``w~ = omega_d - omega``. Predicting the
acceleration with the model, ``omega' = M^-1 (-C omega - K theta - g + B f + tau_hat)``,
and solving for ``tau_d = B f`` gives eqs. 24-25::

    tau_d = (beta + (I - alpha) M_d M^-1)^-1 H
    H = (I - alpha)(M_d omega_d' + C_d w~ + K_d th~) + s alpha K_tau tau_p_hat
        + (I - alpha) M_d M^-1 (C omega + K theta + g - tau_hat)

Modes (``s`` is the sign of the torque term; the paper's law has s = -1):

* ``passive``: the paper's eq. 44 set-up, alpha = K_tau = 0 and beta = 0, desired
  state = the reference motion of eq. 43; the error then obeys
  ``M_d w~' + C_d w~ + K_d th~ = 0`` (computed-torque tracking).
* ``active-resistive``: the paper's law with eq. 41 gains, beta = I, s = -1 and
  the desired state the patient's own state N_d samples ago (eq. 23).
* ``active-assisted``: the same structure with s = +1 (the robot adds
  alpha K_tau of the patient's torque) and the reference motion as desired state.

Pure computation, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

__all__ = ["MODES", "GainError", "ImpedanceGains", "commanded_torque"]

MODES = ("passive", "active-resistive", "active-assisted")


class GainError(ValueError):
    """Controller gains that are out of range or make the law undefined."""


def _pair(value, name: str) -> tuple[float, float]:
    if isinstance(value, (int, float)):
        value = (value, value)
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise GainError(f"{name} must be a number or a (hip, knee) pair, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise GainError(f"{name} must be finite, got {value!r}")
    return a, b


@dataclass(frozen=True)
class ImpedanceGains:
    """Gains of eqs. 21-25 per joint (hip, knee); defaults are eq. 41 (active-resistive).

    Parameters
    ----------
    mode : str
        One of :data:`MODES`.
    alpha : pair in [0, 1]
        Share of torque opposition versus position opposition (printed **a** in eq. 41).
    K_tau : pair >= 0
        Torque gain (printed K_r); positive in the active modes (the paper: positive definite).
    M_d_Nms2_per_rad, C_d_Nms_per_rad, K_d_Nm_per_rad : pairs
        Desired inertia (> 0), damping (> 0) and stiffness (>= 0; > 0 in the modes
        that track the reference).
    beta : pair >= 0
        beta of eq. 21 (I in the active modes, 0 in passive).
    N_d : int >= 1
        Delay of the desired state in samples (eq. 23, active-resistive).

    Raises
    ------
    GainError
        A gain out of range, or a law that is undefined (beta_j = 0 with alpha_j = 1).

    Examples
    --------
    >>> ImpedanceGains(alpha=1.5)
    Traceback (most recent call last):
    ...
    backend.resist.impedance.GainError: alpha must lie in [0, 1] for each joint, got (1.5, 1.5)
    """

    mode: str = "active-resistive"
    alpha: tuple[float, float] = (0.8, 0.8)
    K_tau: tuple[float, float] = (0.8, 0.8)
    M_d_Nms2_per_rad: tuple[float, float] = (1.0, 1.0)
    C_d_Nms_per_rad: tuple[float, float] = (12.0, 12.0)
    K_d_Nm_per_rad: tuple[float, float] = (25.0, 25.0)
    beta: tuple[float, float] = (1.0, 1.0)
    N_d: int = 2

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise GainError(f"unknown mode {self.mode!r}; choose one of {', '.join(MODES)}")
        for name in ("alpha", "K_tau", "M_d_Nms2_per_rad", "C_d_Nms_per_rad", "K_d_Nm_per_rad", "beta"):
            object.__setattr__(self, name, _pair(getattr(self, name), name))
        if isinstance(self.N_d, bool) or int(self.N_d) != self.N_d or self.N_d < 1:
            raise GainError(f"N_d must be an integer >= 1 (samples), got {self.N_d!r}")
        object.__setattr__(self, "N_d", int(self.N_d))
        if not all(0.0 <= a <= 1.0 for a in self.alpha):
            raise GainError(f"alpha must lie in [0, 1] for each joint, got {self.alpha}")
        for name in ("K_tau", "C_d_Nms_per_rad", "K_d_Nm_per_rad", "beta"):
            if any(v < 0 for v in getattr(self, name)):
                raise GainError(f"{name} must be >= 0 for each joint, got {getattr(self, name)} (negative gains destabilise the law)")
        if any(v <= 0 for v in self.M_d_Nms2_per_rad):
            raise GainError(f"M_d must be > 0 for each joint, got {self.M_d_Nms2_per_rad}")
        if any(v <= 0 for v in self.C_d_Nms_per_rad):
            raise GainError(f"C_d must be > 0 for each joint (an undamped error), got {self.C_d_Nms_per_rad}")
        for j in range(2):
            if self.beta[j] == 0.0 and self.alpha[j] == 1.0:
                raise GainError(f"joint {j + 1}: beta = 0 with alpha = 1 leaves eq. 24 undefined")
        if self.mode == "passive":
            if any(self.alpha) or any(self.K_tau):
                raise GainError("passive mode needs alpha = 0 and K_tau = 0 (eq. 44)")
        else:
            if any(v <= 0 for v in self.K_tau):
                raise GainError(f"{self.mode} needs K_tau > 0 for each joint (positive definite), got {self.K_tau}")
        if self.mode != "active-resistive" and any(v <= 0 for v in self.K_d_Nm_per_rad):
            raise GainError(f"{self.mode} tracks the reference and needs K_d > 0, got {self.K_d_Nm_per_rad}")

    @property
    def torque_sign(self) -> float:
        """s of the law: -1 opposes the patient's torque, +1 assists it."""
        return 1.0 if self.mode == "active-assisted" else -1.0

    @property
    def tracks_reference(self) -> bool:
        """Whether the desired state is the reference motion (else the delayed own state)."""
        return self.mode != "active-resistive"

    @classmethod
    def passive(cls, M_d=1.0, C_d=12.0, K_d=25.0) -> "ImpedanceGains":
        """Passive mode: eq. 44 error dynamics along the reference (alpha = beta = K_tau = 0)."""
        return cls("passive", 0.0, 0.0, M_d, C_d, K_d, 0.0, 1)

    @classmethod
    def active_resistive(cls, alpha=0.8, K_tau=0.8, M_d=1.0, C_d=12.0, K_d=25.0, N_d=2) -> "ImpedanceGains":
        """The paper's active-resistive law with the gains of eq. 41 (defaults)."""
        return cls("active-resistive", alpha, K_tau, M_d, C_d, K_d, 1.0, N_d)

    @classmethod
    def active_assisted(cls, alpha=0.5, K_tau=0.5, M_d=1.0, C_d=12.0, K_d=25.0) -> "ImpedanceGains":
        """Active-assisted: the same law assisting the patient's torque along the reference.

        alpha and K_tau default to 0.5 (a choice: the paper gives no assisted gains).
        """
        return cls("active-assisted", alpha, K_tau, M_d, C_d, K_d, 1.0, 1)

    def as_dict(self) -> dict:
        """JSON-ready copy."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def commanded_torque(
    g: ImpedanceGains,
    M: tuple[float, float, float],
    bias: tuple[float, float],
    tau_hat: tuple[float, float],
    tau_p_hat: tuple[float, float],
    theta_err: tuple[float, float],
    omega_err: tuple[float, float],
    omega_dot_d: tuple[float, float],
) -> tuple[float, float]:
    """tau_d of eqs. 24-25 (plain floats).

    Parameters
    ----------
    g : ImpedanceGains
    M : (M11, M12, M22)
        Mass matrix at theta(k).
    bias : (2,)
        ``C omega + K theta + g`` at sample k (C = C' + C'').
    tau_hat, tau_p_hat : (2,)
        Estimated body and patient torques (eqs. 14, 18).
    theta_err, omega_err : (2,)
        ``theta_d - theta`` and ``omega_d - omega``.
    omega_dot_d : (2,)
        Desired acceleration.

    Examples
    --------
    >>> g = ImpedanceGains.passive()
    >>> # At rest on the reference with no body torque, tau_d is the inverse dynamics M omega_dot_d + bias.
    >>> tau = commanded_torque(g, (2.0, 0.5, 0.2), (1.0, 0.5), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (1.0, 0.0))
    >>> [round(v, 9) for v in tau]
    [3.0, 1.0]
    """
    m11, m12, m22 = M
    det = m11 * m22 - m12 * m12
    i11, i12, i22 = m22 / det, -m12 / det, m11 / det  # M^-1
    a1, a2 = g.alpha
    q1, q2 = (1.0 - a1) * g.M_d_Nms2_per_rad[0], (1.0 - a2) * g.M_d_Nms2_per_rad[1]
    s = g.torque_sign
    # (I - alpha) M_d M^-1 (C omega + K theta + g - tau_hat)
    e1, e2 = bias[0] - tau_hat[0], bias[1] - tau_hat[1]
    p1, p2 = i11 * e1 + i12 * e2, i12 * e1 + i22 * e2
    h1 = ((1.0 - a1) * (g.M_d_Nms2_per_rad[0] * omega_dot_d[0] + g.C_d_Nms_per_rad[0] * omega_err[0]
                        + g.K_d_Nm_per_rad[0] * theta_err[0]) + s * a1 * g.K_tau[0] * tau_p_hat[0] + q1 * p1)
    h2 = ((1.0 - a2) * (g.M_d_Nms2_per_rad[1] * omega_dot_d[1] + g.C_d_Nms_per_rad[1] * omega_err[1]
                        + g.K_d_Nm_per_rad[1] * theta_err[1]) + s * a2 * g.K_tau[1] * tau_p_hat[1] + q2 * p2)
    # A = beta + diag(q) M^-1
    A11, A12 = g.beta[0] + q1 * i11, q1 * i12
    A21, A22 = q2 * i12, g.beta[1] + q2 * i22
    dA = A11 * A22 - A12 * A21
    return (A22 * h1 - A12 * h2) / dA, (A11 * h2 - A21 * h1) / dA
