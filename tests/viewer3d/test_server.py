"""The viewer process's session table and telemetry intake (no viser, no Zenoh)."""

from __future__ import annotations

import time

import numpy as np

from backend.session.cable_law import CableLawSpec
from backend.viewer3d.server import LiveCableSessions, requested_session
from hardware.protocol.frames import StateFrame, TelemetryFrame, encode

CHANNELS = list(CableLawSpec.channels)


def _entry(sid: str, state: str = "running", started_at: str = "2026-01-01T10:00:00", channels=CHANNELS) -> dict:
    return {"session_id": sid, "device_id": "cable-1", "state": state, "started_at": started_at,
            "channels": channels, "device_info": None}


def _batch(seq: int, rows: np.ndarray) -> bytes:
    return encode(TelemetryFrame(seq, time.time_ns(), rows))


def test_newest_row_of_each_batch_is_kept_and_everything_counted():
    table = LiveCableSessions(None, "demo")
    table.update([_entry("s1")])
    rows = np.arange(4 * len(CHANNELS), dtype=float).reshape(4, len(CHANNELS))
    table.on_telemetry("s1", _batch(1, rows))
    table.on_telemetry("s1", _batch(2, rows[:2] + 1000.0))
    live, seq, row = table.latest("s1")
    assert seq == 2 and row[0] == rows[1, 0] + 1000.0
    status = table.status()["s1"]
    assert (status["frames"], status["samples"], status["rejected"]) == (2, 6, 0)
    t = CHANNELS.index("t_s")
    assert status["first_t_s"] == rows[0, t] and status["last_t_s"] == rows[1, t] + 1000.0


def test_frames_that_are_not_this_sessions_telemetry_are_counted_as_rejected():
    table = LiveCableSessions(None, "demo")
    table.update([_entry("s1")])
    table.on_telemetry("s1", b"\x00garbage")
    table.on_telemetry("s1", _batch(1, np.zeros((3, 5))))  # another law's channels
    table.on_telemetry("s1", encode(StateFrame(1, time.time_ns(), 0, 0, (0.0,) * 4)))
    table.on_telemetry("unknown", _batch(1, np.zeros((1, len(CHANNELS)))))  # not in the table: ignored
    assert table.status()["s1"]["rejected"] == 3
    assert table.latest("s1")[1:] == (0, None)
    assert table.latest("unknown") == (None, 0, None)


def test_the_table_follows_the_supervisor_live_first_newest_first():
    table = LiveCableSessions(None, "demo")
    table.update([_entry("old", started_at="2026-01-01T09:00:00"), _entry("new", started_at="2026-01-01T11:00:00"),
                  _entry("done", state="stopped", started_at="2026-01-01T12:00:00")])
    assert [sid for _label, sid in table.choices()] == ["new", "old", "done"]
    v = table.version
    table.update([_entry("new", state="stopped", started_at="2026-01-01T11:00:00")])
    assert table.version > v and [sid for _l, sid in table.choices()] == ["new"]
    assert "stopped" in table.choices()[0][0]
    v = table.version
    table.update([_entry("new", state="stopped", started_at="2026-01-01T11:00:00")])
    assert table.version == v  # nothing changed: the dropdowns are left alone


def test_a_session_whose_telemetry_lacks_the_views_channels_is_left_out():
    table = LiveCableSessions(None, "demo")
    table.update([_entry("knee", channels=["t_s", "theta_rad"]), _entry("s1")])
    assert [sid for _l, sid in table.choices()] == ["s1"]


def test_the_websocket_path_names_the_session():
    assert requested_session("/sessions/0b1c2d3e-aaaa-bbbb-cccc-123456789abc") == "0b1c2d3e-aaaa-bbbb-cccc-123456789abc"
    assert requested_session("/sessions/x?foo=1") == "x"
    for path in (None, "", "/", "/sessions", "/sessions/", "/other/x", "/sessions/a$b", "/sessions/" + "a" * 65):
        assert requested_session(path) is None


def test_a_page_opened_for_one_session_lists_only_that_session():
    """The relay is pinned to one session: its page must not offer the site's other sessions."""
    from types import SimpleNamespace

    from backend.viewer3d.server import _ClientView

    class Handle(SimpleNamespace):
        def on_update(self, fn):
            self.callback = fn

    class Gui:
        def __init__(self):
            self.handles = []

        def add_dropdown(self, label, options, initial_value=None, disabled=False):
            h = Handle(label=label, options=tuple(options), value=initial_value, disabled=disabled)
            self.handles.append(h)
            return h

        def add_markdown(self, text):
            return Handle(content=text)

    table = SimpleNamespace(version=1, choices=lambda: [("cable-1 · aaaa · running", "aaaa"), ("cable-2 · bbbb · running", "bbbb")])
    pinned = _ClientView(SimpleNamespace(gui=Gui()), table, 25.0, requested="bbbb")
    pinned.sync_choices()
    assert pinned.dropdown.disabled and list(pinned.dropdown.options) == ["cable-2 · bbbb · running"]
    assert pinned.selected == "bbbb"
    free = _ClientView(SimpleNamespace(gui=Gui()), table, 25.0, requested=None)
    free.sync_choices()
    assert not free.dropdown.disabled and len(free.dropdown.options) == 2
