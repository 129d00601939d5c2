"""What the 3-D view of the cable robot draws, computed from telemetry (no I/O).

The leg of seed 001 moves in the sagittal plane. Its model
(:mod:`hardware.plants.cable_leg`) works in a 2-D hip frame, x anterior and
y up; the view puts that plane at y = 0 of a z-up 3-D scene (viser's default
up), so a 2-D point (x, y) is drawn at (x, 0, y).

Cable tensions are mapped to colour and width on a logarithmic scale between
0.1 N and 100 N (the robot's F_min and F_max of seed 001, eq. 41): the limits
span three decades, and a linear scale would draw every cable below 5 N, the
near-slack ones included, the same.

The viewer redraws at most :data:`MAX_REDRAW_HZ` times a second, whatever the
telemetry rate (the session publishes a batch every 40 ms, the loop runs at
100 Hz): :class:`RedrawLimiter` decides when.

Examples
--------
>>> channels = ("t_s", "theta_hip_rad", "theta_knee_rad", "theta_d_hip_rad", "theta_d_knee_rad",
...             "f1_N", "f2_N", "f3_N", "f4_N")
>>> cols = ChannelMap.from_channels(channels)
>>> frame = scene_frame([1.0, 0.0, 0.0, -0.5, 0.4, 0.1, 10.0, 100.0, 100.0], cols)
>>> round(float(frame.measured.joints_m[2][2]), 3)   # the ankle, 0.938 m below the hip
-0.938
>>> [round(w, 1) for w in frame.cables.widths_px]
[2.5, 7.5, 10.0, 10.0]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hardware.plants.cable_leg import (
    TABLE2_PATIENT,
    TABLE3_CABLES,
    CableGeometry,
    LegParameters,
    anchor_points,
    attachment_points,
    joint_positions,
)

__all__ = [
    "MAX_REDRAW_HZ",
    "TICK_TOLERANCE_S",
    "SceneInputError",
    "TensionScale",
    "LegPose3D",
    "CableStyle",
    "SceneFrame",
    "ChannelMap",
    "RedrawLimiter",
    "plane_to_3d",
    "leg_pose",
    "cable_style",
    "scene_frame",
    "geometry_from_info",
]

#: Redraws per second at most, per viewer (a browser draws at 60 Hz; 30 is smooth
#: for a leg moving at 0.5 Hz and halves the websocket traffic).
MAX_REDRAW_HZ = 30.0
#: How much earlier than ``1 / max_rate_hz`` a redraw may come (see :class:`RedrawLimiter`).
TICK_TOLERANCE_S = 0.001

# Low, middle and high tension colours (RGB in [0, 1]): blue, amber, red.
_RAMP = np.array([[0.0, 0.3, 0.9], [0.95, 0.6, 0.0], [0.75, 0.0, 0.0]])


class SceneInputError(ValueError):
    """Telemetry or settings the view cannot draw (missing channel, NaN angle, bad scale)."""


@dataclass(frozen=True)
class TensionScale:
    """How a cable tension is shown: colour and line width, logarithmic in tension.

    Parameters
    ----------
    f_min_N, f_max_N : float
        Tensions drawn at the bottom and the top of the scale (defaults: seed
        001's F_min and F_max); tensions outside are drawn at the ends.
    min_width_px, max_width_px : float
        Line width (screen pixels) at ``f_min_N`` and ``f_max_N``.

    Raises
    ------
    SceneInputError
        If ``0 < f_min_N < f_max_N`` or ``0 < min_width_px <= max_width_px`` does not hold.

    Examples
    --------
    >>> s = TensionScale()
    >>> s.fraction(0.1), s.fraction(100.0), round(s.fraction(math.sqrt(10.0)), 3)
    (0.0, 1.0, 0.5)
    """

    f_min_N: float = 0.1
    f_max_N: float = 100.0
    min_width_px: float = 2.5
    max_width_px: float = 10.0

    def __post_init__(self) -> None:
        values = (self.f_min_N, self.f_max_N, self.min_width_px, self.max_width_px)
        if not all(math.isfinite(v) for v in values):
            raise SceneInputError(f"tension scale must be finite, got {values!r}")
        if not 0.0 < self.f_min_N < self.f_max_N:
            raise SceneInputError(f"tension scale needs 0 < f_min_N < f_max_N, got {self.f_min_N!r}, {self.f_max_N!r}")
        if not 0.0 < self.min_width_px <= self.max_width_px:
            raise SceneInputError(
                f"line widths need 0 < min_width_px <= max_width_px, got {self.min_width_px!r}, {self.max_width_px!r}"
            )

    def fraction(self, tension_N: float) -> float:
        """Position of ``tension_N`` on the scale, 0 at ``f_min_N``, 1 at ``f_max_N`` (clipped).

        Raises
        ------
        SceneInputError
            If the tension is NaN or infinite.
        """
        f = float(tension_N)
        if not math.isfinite(f):
            raise SceneInputError(f"cable tension must be finite, got {tension_N!r}")
        if f <= self.f_min_N:
            return 0.0
        if f >= self.f_max_N:
            return 1.0
        return math.log(f / self.f_min_N) / math.log(self.f_max_N / self.f_min_N)

    def colour(self, tension_N: float) -> tuple[float, float, float]:
        """RGB in [0, 1]: blue at ``f_min_N``, amber half-way (in log), red at ``f_max_N``."""
        u = 2.0 * self.fraction(tension_N)
        i = min(int(u), 1)
        a = u - i
        rgb = (1.0 - a) * _RAMP[i] + a * _RAMP[i + 1]
        return (float(rgb[0]), float(rgb[1]), float(rgb[2]))

    def width_px(self, tension_N: float) -> float:
        """Line width in screen pixels, linear in the scale's fraction."""
        return self.min_width_px + (self.max_width_px - self.min_width_px) * self.fraction(tension_N)


@dataclass(frozen=True)
class LegPose3D:
    """The leg and its cables at one pose, metres, in the 3-D scene (z up, leg in y = 0).

    Attributes
    ----------
    joints_m : ndarray, shape (3, 3)
        Hip, knee, ankle.
    anchors_m : ndarray, shape (4, 3)
        Fixed cable anchors P_1..P_4.
    attachments_m : ndarray, shape (4, 3)
        Cable attachment points A_1..A_4 on the thigh (1-2) and the shank (3-4).
    """

    joints_m: np.ndarray
    anchors_m: np.ndarray
    attachments_m: np.ndarray

    @property
    def limb_segments_m(self) -> np.ndarray:
        """Thigh (hip-knee) and shank (knee-ankle), shape (2, 2, 3)."""
        j = self.joints_m
        return np.stack([j[0:2], j[1:3]])

    @property
    def cable_segments_m(self) -> np.ndarray:
        """Cable i from its anchor to its attachment, shape (4, 2, 3)."""
        return np.stack([self.anchors_m, self.attachments_m], axis=1)

    @property
    def cable_lengths_m(self) -> np.ndarray:
        """|P_i - A_i|, shape (4,)."""
        return np.linalg.norm(self.anchors_m - self.attachments_m, axis=1)


@dataclass(frozen=True)
class CableStyle:
    """Colour and width of each cable for its tension.

    Attributes
    ----------
    tensions_N : tuple of 4 floats
    colours_rgb : tuple of 4 (r, g, b) in [0, 1]
    widths_px : tuple of 4 floats
    """

    tensions_N: tuple[float, ...]
    colours_rgb: tuple[tuple[float, float, float], ...]
    widths_px: tuple[float, ...]


@dataclass(frozen=True)
class SceneFrame:
    """One redraw: the measured pose, the reference pose (drawn ghosted), the cables' style."""

    t_s: float
    theta_rad: tuple[float, float]
    theta_d_rad: tuple[float, float]
    measured: LegPose3D
    reference: LegPose3D
    cables: CableStyle


def plane_to_3d(points_2d) -> np.ndarray:
    """Sagittal-plane points (x anterior, y up), shape (n, 2), to the scene's (x, 0, y), shape (n, 3).

    Examples
    --------
    >>> plane_to_3d([[0.1, -0.5]]).tolist()
    [[0.1, 0.0, -0.5]]
    """
    p = np.asarray(points_2d, dtype=float).reshape(-1, 2)
    out = np.zeros((p.shape[0], 3))
    out[:, 0] = p[:, 0]
    out[:, 2] = p[:, 1]
    return out


def _check_angles(theta, what: str) -> tuple[float, float]:
    try:
        t1, t2 = (float(v) for v in theta)
    except (TypeError, ValueError) as exc:
        raise SceneInputError(f"{what} must be two angles (hip, knee) in rad, got {theta!r}") from exc
    if not (math.isfinite(t1) and math.isfinite(t2)):
        raise SceneInputError(f"{what} must be finite, got ({t1!r}, {t2!r})")
    return t1, t2


def leg_pose(theta, leg: LegParameters = TABLE2_PATIENT, cables: CableGeometry = TABLE3_CABLES) -> LegPose3D:
    """Joints, anchors and cable attachments at joint angles ``theta`` = (hip, knee), rad.

    Same geometry as :func:`hardware.plants.cable_leg.cable_scene`, put into the 3-D scene.

    Raises
    ------
    SceneInputError
        If ``theta`` is not two finite angles.
    """
    t = _check_angles(theta, "theta")
    return LegPose3D(
        joints_m=plane_to_3d(joint_positions(t, leg)),
        anchors_m=plane_to_3d(anchor_points(cables)),
        attachments_m=plane_to_3d(attachment_points(t, leg, cables)),
    )


def cable_style(tensions_N: Sequence[float], scale: TensionScale = TensionScale()) -> CableStyle:
    """Colour and width of the 4 cables for their tensions.

    Raises
    ------
    SceneInputError
        If there are not 4 tensions or one is NaN/infinite.

    Examples
    --------
    >>> cable_style([0.1, 0.1, 100.0, 100.0]).colours_rgb[2]
    (0.75, 0.0, 0.0)
    """
    f = tuple(float(v) for v in tensions_N)
    if len(f) != 4:
        raise SceneInputError(f"the cable robot has 4 cables, got {len(f)} tensions")
    return CableStyle(f, tuple(scale.colour(v) for v in f), tuple(scale.width_px(v) for v in f))


@dataclass(frozen=True)
class ChannelMap:
    """Where the view's inputs are in a telemetry row (indices into the session's channels)."""

    t_s: int
    theta: tuple[int, int]
    theta_d: tuple[int, int]
    forces: tuple[int, int, int, int]

    NEEDED = (
        "t_s",
        "theta_hip_rad",
        "theta_knee_rad",
        "theta_d_hip_rad",
        "theta_d_knee_rad",
        "f1_N",
        "f2_N",
        "f3_N",
        "f4_N",
    )

    @classmethod
    def from_channels(cls, channels: Sequence[str]) -> "ChannelMap":
        """Indices of the needed channels in ``channels`` (a session law's ``channels``).

        Raises
        ------
        SceneInputError
            Naming the channels that are missing.
        """
        index = {name: i for i, name in enumerate(channels)}
        missing = [name for name in cls.NEEDED if name not in index]
        if missing:
            raise SceneInputError(f"telemetry lacks the channel(s) {', '.join(missing)} the 3-D view needs")
        return cls(
            t_s=index["t_s"],
            theta=(index["theta_hip_rad"], index["theta_knee_rad"]),
            theta_d=(index["theta_d_hip_rad"], index["theta_d_knee_rad"]),
            forces=tuple(index[f"f{i}_N"] for i in range(1, 5)),
        )

    @property
    def width(self) -> int:
        """The smallest row length that holds every needed channel."""
        return 1 + max(self.t_s, *self.theta, *self.theta_d, *self.forces)


def scene_frame(
    row: Sequence[float],
    columns: ChannelMap,
    leg: LegParameters = TABLE2_PATIENT,
    cables: CableGeometry = TABLE3_CABLES,
    scale: TensionScale = TensionScale(),
) -> SceneFrame:
    """Everything one redraw needs, from one telemetry row.

    Raises
    ------
    SceneInputError
        If the row is too short or an angle or tension in it is NaN/infinite.
    """
    if len(row) < columns.width:
        raise SceneInputError(f"telemetry row has {len(row)} values, the 3-D view needs at least {columns.width}")
    theta = _check_angles((row[columns.theta[0]], row[columns.theta[1]]), "theta")
    theta_d = _check_angles((row[columns.theta_d[0]], row[columns.theta_d[1]]), "reference theta_d")
    return SceneFrame(
        t_s=float(row[columns.t_s]),
        theta_rad=theta,
        theta_d_rad=theta_d,
        measured=leg_pose(theta, leg, cables),
        reference=leg_pose(theta_d, leg, cables),
        cables=cable_style([row[i] for i in columns.forces], scale),
    )


def geometry_from_info(info: dict | None) -> tuple[LegParameters, CableGeometry]:
    """The leg and cable geometry a cable device reports in its ``info`` (Table 2-3 defaults).

    Raises
    ------
    SceneInputError
        If the info holds parameters the models refuse.

    Examples
    --------
    >>> leg, cables = geometry_from_info({"leg": {"l1_m": 0.5}})
    >>> leg.l1_m, cables.anchors_m[0]
    (0.5, (0.1, 2.0))
    """
    info = info or {}
    try:
        leg = LegParameters(**info["leg"]) if info.get("leg") else TABLE2_PATIENT
        c = info.get("cables")
        cables = (
            CableGeometry(anchors_m=tuple(tuple(p) for p in c["anchors_m"]), d=tuple(c["d"]), w_m=tuple(c["w_m"]))
            if c
            else TABLE3_CABLES
        )
    except (TypeError, KeyError, ValueError) as exc:
        raise SceneInputError(f"device info has an unusable leg or cable geometry: {exc}") from exc
    return leg, cables


class RedrawLimiter:
    """Lets a redraw through at most ``max_rate_hz`` times a second, and only for new data.

    A redraw comes at least ``1 / max_rate_hz`` after the previous one, less
    :data:`TICK_TOLERANCE_S`: a redraw loop ticking at twice the rate lands
    two ticks a hair (floating point, timer jitter) before the full interval,
    and without the tolerance it would wait for a third tick and draw at
    two thirds of the rate.

    Parameters
    ----------
    max_rate_hz : float
        Highest redraw rate.

    Raises
    ------
    SceneInputError
        If ``max_rate_hz`` is not positive and finite.

    Examples
    --------
    >>> lim = RedrawLimiter(30.0)
    >>> [lim.ready(t, data_seq=1) for t in (0.0, 0.01, 0.04)]   # the third: 40 ms later, but nothing new
    [True, False, False]
    >>> lim.ready(0.05, data_seq=2), lim.redraws
    (True, 2)
    """

    def __init__(self, max_rate_hz: float = MAX_REDRAW_HZ):
        if not (math.isfinite(max_rate_hz) and max_rate_hz > 0):
            raise SceneInputError(f"max_rate_hz must be positive, got {max_rate_hz!r}")
        self.min_interval_s = 1.0 / max_rate_hz
        self._last_s = -math.inf
        self._last_seq: int | None = None
        self.redraws = 0

    def ready(self, now_s: float, data_seq: int) -> bool:
        """True (and counted) if ``data_seq`` is new and the last redraw is far enough back."""
        if data_seq == self._last_seq or now_s - self._last_s < self.min_interval_s - TICK_TOLERANCE_S:
            return False
        self._last_s, self._last_seq = now_s, data_seq
        self.redraws += 1
        return True

    def forget(self) -> None:
        """Draw the next data whatever its sequence (e.g. the viewer chose another session)."""
        self._last_seq = None
