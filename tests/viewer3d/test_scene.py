"""The 3-D view's scene: geometry as the cable model's, tension colours and widths, redraw rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backend.session.cable_law import CableLawSpec
from backend.viewer3d.scene import (
    MAX_REDRAW_HZ,
    TICK_TOLERANCE_S,
    ChannelMap,
    RedrawLimiter,
    SceneInputError,
    TensionScale,
    cable_style,
    geometry_from_info,
    leg_pose,
    plane_to_3d,
    scene_frame,
)
from hardware.plants.cable_leg import CableGeometry, LegParameters, ReferenceMotion, cable_scene
from hardware.sim.cable_robot import CableRobotSimulator

POSES_RAD = [(0.0, 0.0), (-math.pi / 3, math.pi / 4), (0.2, 1.9), (-1.5, 0.05)]


@pytest.mark.parametrize("theta", POSES_RAD)
def test_leg_pose_is_cable_scene_in_the_sagittal_plane(theta):
    pose = leg_pose(theta)
    ref = cable_scene(theta)
    np.testing.assert_allclose(pose.joints_m[:, [0, 2]], ref["joints"], atol=1e-12)
    np.testing.assert_allclose(pose.anchors_m[:, [0, 2]], ref["anchors"], atol=1e-12)
    np.testing.assert_allclose(pose.attachments_m[:, [0, 2]], ref["attachments"], atol=1e-12)
    np.testing.assert_allclose(pose.cable_lengths_m, ref["cable_lengths_m"], atol=1e-12)
    for part in (pose.joints_m, pose.anchors_m, pose.attachments_m):
        assert np.all(part[:, 1] == 0.0)  # the leg moves in y = 0
    # Segments join the right points: thigh ends where the shank starts, cables run anchor -> attachment.
    np.testing.assert_array_equal(pose.limb_segments_m[0, 1], pose.limb_segments_m[1, 0])
    np.testing.assert_array_equal(pose.cable_segments_m[:, 0], pose.anchors_m)
    np.testing.assert_array_equal(pose.cable_segments_m[:, 1], pose.attachments_m)
    # Link lengths of Table 2, whatever the pose.
    thigh, shank = np.linalg.norm(np.diff(pose.joints_m, axis=0), axis=1)
    assert thigh == pytest.approx(0.472) and shank == pytest.approx(0.466)


def test_leg_pose_follows_the_device_geometry():
    leg = LegParameters(l1_m=0.5, l2_m=0.4)
    cables = CableGeometry(anchors_m=((0.0, 1.5), (-0.8, -1.5), (0.3, 1.5), (0.8, -1.5)))
    theta = (-0.4, 0.7)
    ref = cable_scene(theta, leg, cables)
    pose = leg_pose(theta, leg, cables)
    np.testing.assert_allclose(pose.attachments_m[:, [0, 2]], ref["attachments"], atol=1e-12)
    np.testing.assert_allclose(pose.anchors_m[:, [0, 2]], ref["anchors"], atol=1e-12)


def test_geometry_from_the_simulators_info_round_trips():
    info = CableRobotSimulator().info()
    leg, cables = geometry_from_info(info)
    assert leg.l1_m == info["leg"]["l1_m"] and cables.anchors_m == tuple(tuple(p) for p in info["cables"]["anchors_m"])
    assert geometry_from_info(None) == geometry_from_info({})  # Tables 2-3
    with pytest.raises(SceneInputError, match="geometry"):
        geometry_from_info({"leg": {"l1_m": -1.0}})
    with pytest.raises(SceneInputError, match="geometry"):
        geometry_from_info({"cables": {"anchors_m": [[0, 0]], "d": [0.3] * 4, "w_m": [0.1] * 4}})


def test_tension_scale_is_logarithmic_between_the_limits_and_clipped_outside():
    s = TensionScale()
    assert s.fraction(0.1) == 0.0 and s.fraction(100.0) == 1.0
    assert s.fraction(1.0) == pytest.approx(1 / 3) and s.fraction(10.0) == pytest.approx(2 / 3)
    assert s.fraction(0.0) == 0.0 and s.fraction(-5.0) == 0.0 and s.fraction(250.0) == 1.0
    assert s.width_px(0.1) == s.min_width_px and s.width_px(100.0) == s.max_width_px
    tensions = np.geomspace(0.1, 100.0, 50)
    widths = [s.width_px(f) for f in tensions]
    assert np.all(np.diff(widths) > 0)  # every decade visibly wider
    for f in (math.nan, math.inf, -math.inf):
        with pytest.raises(SceneInputError, match="finite"):
            s.fraction(f)


def test_tension_colours_go_blue_amber_red_and_redness_grows_with_tension():
    s = TensionScale()
    low, mid, high = s.colour(0.1), s.colour(math.sqrt(0.1 * 100.0)), s.colour(100.0)
    assert low[2] > 0.8 and low[0] < 0.1  # blue at F_min
    assert mid[0] > 0.9 and mid[1] > 0.5 and mid[2] < 0.1  # amber half-way in log
    assert high[0] > 0.7 and high[1] < 0.1 and high[2] < 0.1  # red at F_max
    reds = [s.colour(f)[0] for f in np.geomspace(0.1, 3.16, 20)]
    blues = [s.colour(f)[2] for f in np.geomspace(0.1, 100.0, 40)]
    assert np.all(np.diff(reds) > 0) and np.all(np.diff(blues) <= 1e-12)
    for c in (low, mid, high):
        assert all(0.0 <= v <= 1.0 for v in c)


def test_bad_scales_and_tensions_are_refused_with_a_message():
    with pytest.raises(SceneInputError, match="f_min_N < f_max_N"):
        TensionScale(f_min_N=10.0, f_max_N=1.0)
    with pytest.raises(SceneInputError, match="f_min_N < f_max_N"):
        TensionScale(f_min_N=0.0)
    with pytest.raises(SceneInputError, match="min_width_px"):
        TensionScale(min_width_px=5.0, max_width_px=2.0)
    with pytest.raises(SceneInputError, match="4 cables"):
        cable_style([1.0, 2.0, 3.0])
    with pytest.raises(SceneInputError, match="finite"):
        cable_style([1.0, 2.0, math.nan, 3.0])


def test_a_cable_session_row_becomes_a_frame():
    columns = ChannelMap.from_channels(CableLawSpec.channels)
    motion = ReferenceMotion()
    (h, k), *_ = motion.at(0.7)
    row = np.zeros(len(CableLawSpec.channels))
    values = {"t_s": 0.7, "theta_hip_rad": h + 0.02, "theta_knee_rad": k - 0.03, "theta_d_hip_rad": h,
              "theta_d_knee_rad": k, "f1_N": 0.1, "f2_N": 3.0, "f3_N": 40.0, "f4_N": 100.0}
    for name, v in values.items():
        row[CableLawSpec.channels.index(name)] = v
    frame = scene_frame(row, columns)
    assert frame.t_s == 0.7 and frame.theta_rad == (h + 0.02, k - 0.03) and frame.theta_d_rad == (h, k)
    np.testing.assert_allclose(frame.measured.joints_m[:, [0, 2]], cable_scene((h + 0.02, k - 0.03))["joints"])
    np.testing.assert_allclose(frame.reference.joints_m[:, [0, 2]], cable_scene((h, k))["joints"])
    assert frame.cables.tensions_N == (0.1, 3.0, 40.0, 100.0)
    assert frame.cables.widths_px[0] < frame.cables.widths_px[1] < frame.cables.widths_px[2] < frame.cables.widths_px[3]


def test_rows_the_view_cannot_draw_are_refused_naming_why():
    with pytest.raises(SceneInputError, match="f3_N, f4_N"):
        ChannelMap.from_channels(("t_s", "theta_hip_rad", "theta_knee_rad", "theta_d_hip_rad", "theta_d_knee_rad", "f1_N", "f2_N"))
    columns = ChannelMap.from_channels(CableLawSpec.channels)
    row = np.ones(len(CableLawSpec.channels))
    with pytest.raises(SceneInputError, match="at least"):
        scene_frame(row[:5], columns)
    bad = row.copy()
    bad[CableLawSpec.channels.index("theta_knee_rad")] = math.nan
    with pytest.raises(SceneInputError, match="theta must be finite"):
        scene_frame(bad, columns)
    bad = row.copy()
    bad[CableLawSpec.channels.index("theta_d_hip_rad")] = math.inf
    with pytest.raises(SceneInputError, match="reference"):
        scene_frame(bad, columns)
    with pytest.raises(SceneInputError):
        leg_pose((0.1,))
    assert plane_to_3d(np.zeros((0, 2))).shape == (0, 3)


@pytest.mark.parametrize("telemetry_hz", [1000.0, 100.0, 25.0, 10.0])
def test_redraws_never_exceed_30_per_second_and_skip_nothing_slower(telemetry_hz):
    """A viewer's redraw loop ticks at 60 Hz; data arrives at ``telemetry_hz``."""
    limiter = RedrawLimiter(MAX_REDRAW_HZ)
    duration_s, tick_s = 10.0, 1.0 / 60.0
    redraw_times = []
    for n in range(int(duration_s / tick_s)):
        now = n * tick_s
        seq = int(now * telemetry_hz)  # the newest sample's number at that moment
        if limiter.ready(now, data_seq=seq):
            redraw_times.append(now)
    rate_hz = (len(redraw_times) - 1) / duration_s
    assert rate_hz <= MAX_REDRAW_HZ
    assert np.all(np.diff(redraw_times) >= 1.0 / MAX_REDRAW_HZ - TICK_TOLERANCE_S)
    if telemetry_hz >= MAX_REDRAW_HZ:
        assert rate_hz >= 0.95 * MAX_REDRAW_HZ  # fast data: the cap is reached, not undercut
    else:
        assert len(redraw_times) == int(duration_s * telemetry_hz)  # slow data: every new sample drawn once
    assert limiter.redraws == len(redraw_times)


def test_redraw_limiter_waits_for_new_data_and_can_be_told_to_forget():
    lim = RedrawLimiter(30.0)
    assert lim.ready(0.0, data_seq=7)
    assert not lim.ready(1.0, data_seq=7)  # nothing new, however long ago
    lim.forget()  # e.g. the viewer chose another session
    assert lim.ready(1.0, data_seq=7)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(SceneInputError, match="max_rate_hz"):
            RedrawLimiter(bad)


def test_redraw_rate_stays_capped_with_a_jittery_redraw_loop():
    rng = np.random.default_rng(7)
    limiter = RedrawLimiter(MAX_REDRAW_HZ)
    now, times = 0.0, []
    while now < 10.0:
        if limiter.ready(now, data_seq=int(now * 1000.0)):  # 1 kHz data
            times.append(now)
        now += 1.0 / 60.0 + rng.uniform(0.0, 0.004)  # a sleep that wakes up to 4 ms late
    assert (len(times) - 1) / (times[-1] - times[0]) <= MAX_REDRAW_HZ
    assert np.diff(times).min() >= 1.0 / MAX_REDRAW_HZ - TICK_TOLERANCE_S
