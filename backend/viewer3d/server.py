"""The 3-D view of the cable robot: a viser server in a process of its own.

The web process relays live data to browsers and must stay light; a viser
server holds a websocket per viewer, serialises scene updates at up to 30 Hz
each, and imports a scene-graph stack (trimesh, imageio) the web process does
not need.  So it runs here, in a child process that:

* takes, through a pipe from :class:`~backend.viewer3d.supervisor.Viewer3DSupervisor`,
  the table of the site's cable sessions (id, device, state, telemetry channels,
  the device's leg and cable geometry), and sends back its status (bound port,
  viewers, per-session frame and redraw counters) every half second;
* subscribes over Zenoh to ``rehab/<site>/sessions/<id>/telemetry`` of each live
  cable session and keeps the newest sample;
* draws, for each browser (viser client) and the session it chose, the thigh and
  the shank, the hip, knee and ankle, the four anchors and cables (colour and
  width from the tension, :mod:`backend.viewer3d.scene`) and the reference pose
  ghosted, redrawing at most :data:`~backend.viewer3d.scene.MAX_REDRAW_HZ` times
  a second and only when a new sample came.

A viewer picks its session with the GUI's dropdown, or opens the page as
``/?websocket=ws://<host>:<port>/sessions/<session_id>`` (the websocket path
names the session; the viser client connects to the URL given in its
``websocket`` parameter).  With no choice it follows the newest live session.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np
import zenoh

from backend.viewer3d.scene import (
    MAX_REDRAW_HZ,
    ChannelMap,
    RedrawLimiter,
    SceneFrame,
    SceneInputError,
    TensionScale,
    geometry_from_info,
    leg_pose,
    scene_frame,
)
from hardware.protocol import keys
from hardware.protocol.frames import FrameDecodeError, TelemetryFrame, decode
from hardware.zenoh_config import make_config

__all__ = ["ViewerSpec", "LiveCableSessions", "viewer_main", "requested_session"]

log = logging.getLogger(__name__)

STATUS_INTERVAL_S = 0.5
# The text panel (angles, tensions) changes too fast to read at 30 Hz.
TEXT_RATE_HZ = 4.0
NO_SESSION = "(no cable session)"
_FINISHED = ("stopped", "estopped", "faulted")

_LIMB_RGB = (25, 28, 40)
_JOINT_RGB = (250, 250, 250)
_GHOST_RGB = (170, 190, 225)
_ANCHOR_RGB = (90, 90, 90)


@dataclass(frozen=True)
class ViewerSpec:
    """What the viewer process needs (picklable).

    Parameters
    ----------
    site : str
        The site whose sessions it shows.
    port : int
        The port to listen on (viser takes the next free one if it is taken; the
        bound port is reported in the status).
    zenoh_connect : tuple of str
        The backend's Zenoh endpoints.
    host : str
        Listening address: loopback by default (the view has no login of its own).
    max_redraw_hz : float
        Redraws per second at most, per viewer.
    """

    site: str
    port: int
    zenoh_connect: tuple[str, ...]
    host: str = "127.0.0.1"
    max_redraw_hz: float = MAX_REDRAW_HZ


class _Live:
    """One cable session as the viewer knows it."""

    def __init__(self, entry: dict):
        self.session_id: str = entry["session_id"]
        self.device_id: str = entry.get("device_id", "")
        self.state: str = entry.get("state", "running")
        self.started_at: str = entry.get("started_at", "")
        self.channels = tuple(entry["channels"])
        self.columns = ChannelMap.from_channels(self.channels)
        self.leg, self.cables = geometry_from_info(entry.get("device_info"))
        self.seq = 0  # newest sample's number (0: none yet)
        self.row: np.ndarray | None = None
        self.frames = 0
        self.samples = 0
        self.rejected = 0
        self.redraws = 0
        # Loop time of the first and the newest sample received: with ``samples``,
        # they show whether the view got every sample in between.
        self.first_t_s: float | None = None
        self.last_t_s: float | None = None
        self.subscriber = None

    @property
    def label(self) -> str:
        return f"{self.device_id} · {self.session_id[:8]} · {self.state}"

    def take_subscriber(self):
        subscriber, self.subscriber = self.subscriber, None
        return subscriber


class LiveCableSessions:
    """The cable sessions of the site and their newest telemetry sample (thread-safe).

    ``update`` comes from the supervisor's table, ``on_telemetry`` from Zenoh's
    threads, ``latest`` from the redraw thread.
    """

    def __init__(self, zenoh_session: zenoh.Session | None, site: str):
        self._zenoh = zenoh_session
        self._site = site
        self._lock = threading.Lock()
        self._sessions: dict[str, _Live] = {}
        self.version = 0  # bumped when the table changes (the dropdowns follow)

    def update(self, table: list[dict]) -> None:
        """Follow the supervisor's table: subscribe to new live sessions, drop gone ones."""
        wanted = {e["session_id"]: e for e in table}
        gone = []  # undeclared outside the lock: Zenoh waits for running callbacks, which take it
        with self._lock:
            changed = False
            for sid in list(self._sessions):
                if sid not in wanted:
                    gone.append(self._sessions.pop(sid).take_subscriber())
                    changed = True
            for sid, entry in wanted.items():
                live = self._sessions.get(sid)
                if live is None:
                    try:
                        live = _Live(entry)
                    except SceneInputError as exc:
                        log.warning("session %s cannot be drawn: %s", sid, exc)
                        continue
                    self._sessions[sid] = live
                    changed = True
                if live.state != entry.get("state", live.state):
                    live.state = entry["state"]
                    changed = True
                finished = live.state in _FINISHED
                if not finished and live.subscriber is None and self._zenoh is not None:
                    live.subscriber = self._zenoh.declare_subscriber(
                        keys.session_key(self._site, sid, "telemetry"), self._callback(live)
                    )
                elif finished:
                    gone.append(live.take_subscriber())  # its last pose stays on screen
            if changed:
                self.version += 1
        for subscriber in gone:
            _undeclare(subscriber)

    def _callback(self, live: _Live):
        def on_sample(sample: zenoh.Sample) -> None:
            self.on_telemetry(live.session_id, sample.payload.to_bytes())

        return on_sample

    def on_telemetry(self, session_id: str, payload: bytes) -> None:
        """Keep the newest row of a telemetry batch; count frames, samples and rejects."""
        with self._lock:
            live = self._sessions.get(session_id)
            if live is None:
                return
            try:
                frame = decode(payload)
            except FrameDecodeError:
                live.rejected += 1
                return
            if not isinstance(frame, TelemetryFrame) or frame.samples.ndim != 2 or frame.samples.shape[1] != len(live.channels):
                live.rejected += 1
                return
            live.frames += 1
            n = frame.samples.shape[0]
            if n == 0:
                return
            live.samples += n
            live.row = np.array(frame.samples[-1], dtype=float)
            if live.first_t_s is None:
                live.first_t_s = float(frame.samples[0, live.columns.t_s])
            live.last_t_s = float(live.row[live.columns.t_s])
            live.seq += 1

    def latest(self, session_id: str) -> tuple[_Live | None, int, np.ndarray | None]:
        """(session, sample number, newest row) of a session."""
        with self._lock:
            live = self._sessions.get(session_id)
            if live is None:
                return None, 0, None
            return live, live.seq, live.row

    def count_redraw(self, session_id: str) -> None:
        with self._lock:
            live = self._sessions.get(session_id)
            if live is not None:
                live.redraws += 1

    def choices(self) -> list[tuple[str, str]]:
        """(label, session id), newest first, live ones before finished ones."""
        with self._lock:
            items = sorted(self._sessions.values(), key=lambda s: s.started_at, reverse=True)
            items.sort(key=lambda s: s.state in _FINISHED)
            return [(s.label, s.session_id) for s in items]

    def status(self) -> dict:
        with self._lock:
            return {
                sid: {
                    "state": s.state,
                    "frames": s.frames,
                    "samples": s.samples,
                    "rejected": s.rejected,
                    "redraws": s.redraws,
                    "first_t_s": s.first_t_s,
                    "last_t_s": s.last_t_s,
                    "subscribed": s.subscriber is not None,
                }
                for sid, s in self._sessions.items()
            }

    def close(self) -> None:
        with self._lock:
            gone = [live.take_subscriber() for live in self._sessions.values()]
        for subscriber in gone:
            _undeclare(subscriber)


def _undeclare(subscriber) -> None:
    if subscriber is not None:
        try:
            subscriber.undeclare()
        except Exception:  # the Zenoh session may be closing
            pass


def requested_session(path: str | None) -> str | None:
    """The session id a viewer's websocket path names (``/sessions/<id>``), if any.

    Examples
    --------
    >>> requested_session("/sessions/3f2a-1b"), requested_session("/"), requested_session("/sessions/a/b")
    ('3f2a-1b', None, None)
    """
    if not path:
        return None
    parts = [p for p in path.partition("?")[0].split("/") if p]
    if len(parts) == 2 and parts[0] == "sessions":
        try:
            return keys.validate_name(parts[1])
        except ValueError:
            return None
    return None


def _rgb8(rgb: tuple[float, float, float]) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in rgb)  # type: ignore[return-value]


class _ClientView:
    """One browser's scene and panel, scoped to its viser client."""

    def __init__(self, client, sessions: LiveCableSessions, max_redraw_hz: float, requested: str | None):
        self.client = client
        self.sessions = sessions
        self.limiter = RedrawLimiter(max_rate_hz=max_redraw_hz)
        self.text_limiter = RedrawLimiter(max_rate_hz=TEXT_RATE_HZ)
        self.requested = requested
        self.selected: str | None = requested
        self.follow_newest = requested is None
        self._version = -1
        self._labels: dict[str, str] = {}
        self._geometry_key = None
        self._lock = threading.Lock()
        gui = client.gui
        # A page opened for one session (the backend's relay, which is pinned to it)
        # lists only that session, greyed out: it must not offer the site's others.
        self.dropdown = gui.add_dropdown("Session", (NO_SESSION,), initial_value=NO_SESSION, disabled=requested is not None)
        self.dropdown.on_update(self._on_choice)
        self.panel = gui.add_markdown("Waiting for a cable session…")
        gui.add_markdown(
            "Cable colour and width: tension, log scale 0.1 N "
            "(<span style='color:#004ce6'>blue</span>) → 3 N "
            "(<span style='color:#f29900'>amber</span>) → 100 N "
            "(<span style='color:#bf0000'>red</span>). Pale leg: reference pose."
        )
        self.handles: dict[str, object] = {}
        self._panel_text = ""

    def _set_panel(self, text: str) -> None:
        if text != self._panel_text:  # each assignment is a message to the browser
            self._panel_text = text
            self.panel.content = text

    # -- session choice ---------------------------------------------------------------
    def _on_choice(self, _event) -> None:
        with self._lock:
            sid = self._labels.get(self.dropdown.value)
            if sid is not None and sid != self.selected:
                self.selected = sid
                self.follow_newest = False
                self.limiter.forget()
                self.text_limiter.forget()

    def sync_choices(self) -> None:
        """Follow the session table in the dropdown (and the newest session if following)."""
        if self._version == self.sessions.version:
            return
        self._version = self.sessions.version
        choices = self.sessions.choices()
        if self.requested is not None:
            choices = [(label, sid) for label, sid in choices if sid == self.requested]
        with self._lock:
            self._labels = {label: sid for label, sid in choices}
            ids = [sid for _label, sid in choices]
            if self.follow_newest and ids:
                self.selected = ids[0]
            elif self.selected not in ids and self.requested in ids:
                self.selected = self.requested
            selected_label = next((label for label, sid in choices if sid == self.selected), None)
            self.limiter.forget()
            self.text_limiter.forget()
        options = [label for label, _sid in choices] or [NO_SESSION]
        self.dropdown.options = options
        self.dropdown.value = selected_label or options[0]

    # -- drawing ----------------------------------------------------------------------
    def _build(self, live) -> None:
        """(Re)create the nodes for a session's geometry."""
        scene = self.client.scene
        for handle in self.handles.values():
            for node in handle if isinstance(handle, list) else (handle,):
                node.remove()
        h: dict[str, object] = {}
        pose = leg_pose((0.0, 0.0), live.leg, live.cables)
        for i, p in enumerate(pose.anchors_m):
            h[f"anchor{i}"] = scene.add_box(f"/robot/anchor{i + 1}", color=_ANCHOR_RGB, dimensions=(0.06, 0.06, 0.06), position=p)
            h[f"anchor_label{i}"] = scene.add_label(f"/robot/anchor{i + 1}/label", f"P{i + 1}", position=(0.05, 0.0, 0.05))
        segments = pose.limb_segments_m
        # Joints and attachments are point clouds, not spheres: their points travel in
        # the same kind of message as the segments' (props), so a browser applies them
        # in the same frame; sphere positions arrived a frame or two apart from the
        # segments and the joints trailed the moving leg.
        # Depth order by a few centimetres off the leg's plane (the camera is at -y): the
        # reference behind, the cables, the leg, its attachment points in front.
        behind, front, joints, frontmost = (0.0, 0.03, 0.0), (0.0, -0.02, 0.0), (0.0, -0.03, 0.0), (0.0, -0.04, 0.0)
        h["ghost_limbs"] = scene.add_line_segments(
            # Wider than the leg: a halo around it, offset where the leg lags the reference.
            "/robot/reference/limbs", segments, _GHOST_RGB, thickness=22.0, thickness_units="screen", position=behind
        )
        h["ghost_joints"] = scene.add_point_cloud(
            "/robot/reference/joints", pose.joints_m[1:], _GHOST_RGB, point_size=0.1, point_shape="circle",
            precision="float32", position=behind,
        )
        h["cables"] = []
        for i in range(4):
            h["cables"].append(
                scene.add_line_segments(
                    f"/robot/cable{i + 1}", pose.cable_segments_m[i : i + 1], (128, 128, 128), thickness=2.0, thickness_units="screen"
                )
            )
        h["limbs"] = scene.add_line_segments(
            "/robot/leg/limbs", segments, _LIMB_RGB, thickness=11.0, thickness_units="screen", position=front
        )
        h["joints"] = scene.add_point_cloud(
            "/robot/leg/joints", pose.joints_m, _JOINT_RGB, point_size=0.07, point_shape="circle", precision="float32",
            position=joints,
        )
        h["attachments"] = scene.add_point_cloud(
            "/robot/attachments", pose.attachments_m, (20, 20, 20), point_size=0.03, point_shape="circle",
            precision="float32", position=frontmost,
        )
        self.handles = h

    def redraw(self, now_s: float) -> None:
        sid = self.selected
        if sid is None:
            return
        live, seq, row = self.sessions.latest(sid)
        if live is None:
            self._set_panel("The chosen session is not live on this backend.")
            return
        if row is None:
            if self.text_limiter.ready(now_s, data_seq=-1):
                self._set_panel(f"**{live.label}**\n\nWaiting for telemetry…")
            return
        if not self.limiter.ready(now_s, data_seq=seq):
            return
        try:
            frame = scene_frame(row, live.columns, live.leg, live.cables, TensionScale())
        except SceneInputError as exc:
            self._set_panel(f"Cannot draw this sample: {exc}")
            return
        key = (live.session_id, live.leg, live.cables)
        with self.client.atomic():
            if key != self._geometry_key:
                self._build(live)
                self._geometry_key = key
            self._apply(frame)
        self.sessions.count_redraw(sid)
        if self.text_limiter.ready(now_s, data_seq=seq):
            self._set_panel(_panel_text(live.label, frame))

    def _apply(self, frame: SceneFrame) -> None:
        h = self.handles
        m, r = frame.measured, frame.reference
        h["limbs"].points = m.limb_segments_m.astype(np.float32)
        h["joints"].points = m.joints_m.astype(np.float32)
        h["ghost_limbs"].points = r.limb_segments_m.astype(np.float32)
        h["ghost_joints"].points = r.joints_m[1:].astype(np.float32)
        h["attachments"].points = m.attachments_m.astype(np.float32)
        segments = m.cable_segments_m.astype(np.float32)
        for i, cable in enumerate(h["cables"]):
            cable.points = segments[i : i + 1]
            cable.colors = np.tile(np.array(_rgb8(frame.cables.colours_rgb[i]), dtype=np.uint8), (1, 2, 1))
            cable.thickness = frame.cables.widths_px[i]


def _panel_text(label: str, frame: SceneFrame) -> str:
    h, k = (math.degrees(v) for v in frame.theta_rad)
    hr, kr = (math.degrees(v) for v in frame.theta_d_rad)
    tensions = " · ".join(f"f{i + 1} {f:.1f}" for i, f in enumerate(frame.cables.tensions_N))
    return (
        f"**{label}**  \n"
        f"t = {frame.t_s:.1f} s  \n"
        f"hip {h:.1f}° (ref {hr:.1f}°), knee {k:.1f}° (ref {kr:.1f}°)  \n"
        f"tensions [N]: {tensions}"
    )


def _connection_path(server, client) -> str | None:
    # viser keeps the client's websocket request privately; reading it is the only
    # way to honour a session named in the URL (the dropdown works without it).
    try:
        return server._websock_server._live_connections[client.client_id].request.path
    except (AttributeError, KeyError):
        return None


def viewer_main(spec: ViewerSpec, conn: Connection) -> None:
    """Entry point of the viewer process: serve, follow the table, redraw, report."""
    # The view is a convenience; the session loops and the web process come first.
    os.nice(10)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s viewer3d %(levelname)s %(message)s")
    import viser  # here, not in the web process

    # A client of the router: a peer would open links into every device and worker.
    session = zenoh.open(make_config(mode="client", connect=list(spec.zenoh_connect)))
    sessions = LiveCableSessions(session, spec.site)
    server = viser.ViserServer(host=spec.host, port=spec.port, label="Cable robot", verbose=False)
    server.gui.configure_theme(show_logo=False, show_share_button=False, control_width="medium")
    server.scene.set_up_direction("+z")
    # Nearly face-on to the leg's plane, a little from the front so it reads as 3-D;
    # far enough to see the four anchors, 2 m above and below the hip.
    server.initial_camera.position = (0.9, -3.7, 0.1)
    server.initial_camera.look_at = (0.1, 0.0, -0.15)
    # A backdrop in the leg's plane, just behind it: metres at a glance.
    server.scene.add_grid("/backdrop", width=3.0, height=4.6, plane="xz", cell_size=0.1, section_size=0.5,
                          position=(0.0, 0.6, 0.0), shadow_opacity=0.0)
    views: dict[int, _ClientView] = {}
    views_lock = threading.Lock()

    @server.on_client_connect
    def _(client) -> None:
        view = _ClientView(client, sessions, spec.max_redraw_hz, requested_session(_connection_path(server, client)))
        with views_lock:
            views[client.client_id] = view

    @server.on_client_disconnect
    def _(client) -> None:
        with views_lock:
            views.pop(client.client_id, None)

    stop = threading.Event()

    def redraw_loop() -> None:
        tick_s = 0.5 / spec.max_redraw_hz  # twice the rate: the limiter, not sleep jitter, sets it
        while not stop.is_set():
            now = time.monotonic()
            with views_lock:
                current = list(views.values())
            for view in current:
                try:
                    view.sync_choices()
                    view.redraw(now)
                except Exception:  # a browser leaving mid-update must not stop the others
                    log.exception("redraw failed for viewer %s", view.client.client_id)
            stop.wait(tick_s)

    drawer = threading.Thread(target=redraw_loop, name="viewer3d-redraw", daemon=True)
    drawer.start()
    conn.send({"type": "ready", "port": server.get_port()})
    last_status = 0.0
    try:
        while True:
            if conn.poll(0.1):
                try:
                    message = conn.recv()
                except EOFError:
                    break  # the web process is gone
                if message.get("type") == "sessions":
                    sessions.update(message["sessions"])
                elif message.get("type") == "stop":
                    break
            now = time.monotonic()
            if now - last_status >= STATUS_INTERVAL_S:
                last_status = now
                with views_lock:
                    n_views = len(views)
                try:
                    conn.send({"type": "status", "port": server.get_port(), "viewers": n_views, "sessions": sessions.status()})
                except (BrokenPipeError, OSError):
                    break
    finally:
        stop.set()
        drawer.join(timeout=2.0)
        sessions.close()
        server.stop()
        session.close()
        conn.close()
