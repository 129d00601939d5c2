"""The web process's side: which sessions the viewer is told about, and the URL it is found at."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone

from backend.session.cable_law import CableLawSpec
from backend.session.runner import SessionState
from backend.viewer3d.supervisor import KEEP_FINISHED, Viewer3DSupervisor, cable_session_table
from backend.viewer3d.views import viewer_url
from hardware.sim.cable_robot import CableRobotSimulator


@dataclass
class _Law:
    channels: tuple


@dataclass
class _WorkerSpec:
    law: _Law
    device_info: dict


@dataclass
class _Runner:
    state: SessionState
    spec: _WorkerSpec


@dataclass
class _Spec:
    device_id: str


@dataclass
class _Session:
    id: str
    device_kind: str
    runner: _Runner
    spec: _Spec = field(default_factory=lambda: _Spec("cable-1"))
    started_at: datetime = field(default_factory=lambda: datetime(2026, 1, 1, tzinfo=timezone.utc))


def _session(sid, kind="cable", state=SessionState.RUNNING, minutes=0):
    info = CableRobotSimulator().info() if kind == "cable" else {"kind": kind}
    return _Session(sid, kind, _Runner(state, _WorkerSpec(_Law(CableLawSpec.channels), info)),
                    started_at=datetime(2026, 1, 1, tzinfo=timezone.utc) + timedelta(minutes=minutes))


def test_only_cable_sessions_go_to_the_viewer_with_their_geometry_and_channels():
    table = cable_session_table([_session("a"), _session("p", kind="pneumatic"), _session("k", kind="knee_exo")])
    assert [e["session_id"] for e in table] == ["a"]
    entry = table[0]
    assert entry["channels"] == list(CableLawSpec.channels) and entry["state"] == "running"
    assert set(entry["device_info"]) == {"leg", "cables"} and entry["device_info"]["leg"]["l1_m"] == 0.472


def test_finished_sessions_are_kept_only_a_few():
    sessions = [_session("live")] + [_session(f"done{i}", state=SessionState.STOPPED, minutes=-i) for i in range(9)]
    table = cable_session_table(sessions)
    assert [e["session_id"] for e in table] == ["live"] + [f"done{i}" for i in range(KEEP_FINISHED)]


def test_the_viewer_process_is_not_started_without_a_live_cable_session():
    listed = [[_session("p", kind="pneumatic")], [_session("c", state=SessionState.STOPPED)]]
    sup = Viewer3DSupervisor(site="demo", port=8081, zenoh_connect=[], list_sessions=lambda: listed[0])
    for sessions in listed:
        sup._list_sessions = lambda s=sessions: s
        sup.poll_once()
    info = sup.info()
    assert sup.starts == 0 and (info["running"], info["port"], info["sessions"]) == (False, None, {})
    sup.close()


def test_viewer_url_is_the_pages_host_on_the_viewers_port():
    assert viewer_url(host="10.1.2.3", port=9001) == "http://10.1.2.3:9001/"
    assert viewer_url(host="::1", port=8081, session_id="s") == "http://[::1]:8081/?websocket=ws://[::1]:8081/sessions/s"


def test_without_viser_the_viewer_is_never_started():
    sup = Viewer3DSupervisor(site="demo", port=8081, zenoh_connect=[], list_sessions=lambda: [_session("c")])
    sup.available = False  # as on a node where viser is not installed
    sup.start()
    sup.poll_once()
    assert sup.starts == 0 and sup.info()["available"] is False and sup.info()["running"] is False
    sup.close()
