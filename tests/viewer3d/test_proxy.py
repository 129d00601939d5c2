"""The relay's pure parts: the URL the live page opens, viser's page files, the frame filter,
and the relay loop (closing, close codes, a slow browser) over fake ends."""

from __future__ import annotations

import asyncio
import gzip
from urllib.parse import parse_qs, urlsplit

import pytest

from backend.viewer3d.proxy import (
    GOING_AWAY,
    INTERNAL_ERROR,
    TRY_AGAIN_LATER,
    RelayStats,
    ViewerFileNotFound,
    client_file,
    passes_to_viewer,
    proxied_url,
    relay,
    upstream_url,
    viser_subprotocols,
)

viser = pytest.importorskip("viser")
import websockets.exceptions  # noqa: E402  (viser's dependency)
from websockets.frames import Close  # noqa: E402


# -- URLs ------------------------------------------------------------------------------


def _websocket_param(url: str) -> str:
    # As viser's client reads it (URLSearchParams decodes percent-escapes like parse_qs).
    return parse_qs(urlsplit(url).query)["websocket"][0]


@pytest.mark.parametrize(
    "scheme, netloc, expected",
    [
        ("http", "127.0.0.1:8000", "ws://127.0.0.1:8000/api/viewer3d/ws/s-1"),
        ("https", "clinic.example", "wss://clinic.example/api/viewer3d/ws/s-1"),
        ("https", "clinic.example:8443", "wss://clinic.example:8443/api/viewer3d/ws/s-1"),
        ("http", "[fe80::1]:8000", "ws://[fe80::1]:8000/api/viewer3d/ws/s-1"),
    ],
)
def test_the_page_url_is_same_origin_and_names_the_relay(scheme, netloc, expected):
    url = proxied_url(scheme=scheme, netloc=netloc, session_id="s-1")
    assert url.startswith("/api/viewer3d/page/?")  # relative: the page's own origin
    assert _websocket_param(url) == expected
    assert ":8081" not in url


def test_the_page_url_refuses_what_it_cannot_build():
    with pytest.raises(ValueError, match="scheme"):
        proxied_url(scheme="ftp", netloc="x", session_id="s")
    with pytest.raises(ValueError, match="host"):
        proxied_url(scheme="http", netloc="", session_id="s")


def test_upstream_and_subprotocols():
    assert upstream_url(40123, "abc") == "ws://127.0.0.1:40123/sessions/abc"
    offered = [f"viser-v{viser.__version__}", "other"]
    assert viser_subprotocols(offered) == [f"viser-v{viser.__version__}"]


# -- viser's page ----------------------------------------------------------------------


def test_the_page_is_visers_client_build():
    page = client_file("")
    assert client_file("index.html") is client_file("index.html")  # read once
    assert client_file("index.html").body == page.body
    assert page.media_type == "text/html; charset=utf-8"
    assert b"<html" in page.body[:200].lower() and len(page.body) > 100_000
    assert gzip.decompress(page.gzipped) == page.body and len(page.gzipped) < 0.9 * len(page.body)


@pytest.mark.parametrize("path", ["../_viser.py", "a/../../x", "..\\_viser.py", "nope.js", "."])
def test_no_file_outside_the_build_and_no_missing_one(path):
    if path == ".":
        assert client_file(path).body == client_file("").body  # "." is the folder: its index
        return
    with pytest.raises(ViewerFileNotFound, match="not a file of viser's client"):
        client_file(path)


# -- the frame filter ------------------------------------------------------------------


def _encode(message) -> bytes:
    import msgspec

    return msgspec.msgpack.encode(message.as_serializable_dict())


def test_gui_changes_stop_at_the_relay_and_the_camera_passes():
    from viser import _messages as m

    gui = m.GuiUpdateMessage(uuid="dropdown-1", updates={"value": "cable-2 · 1234abcd · running"})
    camera = m.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.9, -3.7, 0.1), fov=1.0, near=0.01, far=100.0,
        image_height=400, image_width=600, look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0),
    )
    assert passes_to_viewer(_encode(gui)) is False
    assert m.Message.deserialize(_encode(gui)).uuid == "dropdown-1"  # the wire format the test assumes
    assert passes_to_viewer(_encode(camera)) is True
    assert passes_to_viewer(b"GuiUpdateMessage but not msgpack \xc1") is True  # viser refuses it itself
    assert passes_to_viewer("text") is True


# -- the relay over fake ends ----------------------------------------------------------


class FakeBrowser:
    def __init__(self, incoming=(), *, stuck=False):
        self.incoming: asyncio.Queue = asyncio.Queue()
        for frame in incoming:
            self.incoming.put_nowait(frame)
        self.sent: list = []
        self.closed: tuple | None = None
        self.stuck = stuck

    async def receive(self):
        return await self.incoming.get()

    async def send(self, frame):
        if self.stuck:
            await asyncio.Event().wait()  # a browser whose socket never drains
        self.sent.append(frame)

    async def close(self, code, reason):
        if self.stuck:
            await asyncio.Event().wait()  # its close cannot go out either
        self.closed = (code, reason)


class FakeViewer:
    """Frames at will (``endless``) or from a list, then a close with ``code``."""

    def __init__(self, frames=(), *, endless=False, code=1000, reason=""):
        self.frames = list(frames)
        self.endless = endless
        self.code, self.reason = code, reason
        self.reads = 0
        self.received: list = []
        self.closed: tuple | None = None
        self.close_code = None
        self.close_reason = None
        self._gone = asyncio.Event()

    async def recv(self):
        if self.endless:
            self.reads += 1
            await asyncio.sleep(0)
            return b"frame %d" % self.reads
        if self.frames:
            self.reads += 1
            return self.frames.pop(0)
        if self.code is None:  # stays open
            await self._gone.wait()
        self.close_code, self.close_reason = self.code, self.reason
        raise websockets.exceptions.ConnectionClosedOK(Close(self.code, self.reason), None)

    async def send(self, frame):
        self.received.append(frame)

    async def close(self, code=1000, reason=""):
        self.closed = (code, reason)
        self._gone.set()


def _run(coro, timeout_s=5.0):
    return asyncio.run(asyncio.wait_for(coro, timeout_s))


def test_frames_go_both_ways_until_the_browser_leaves():
    from viser import _messages as m

    gui = _encode(m.GuiUpdateMessage(uuid="d", updates={"value": "x"}))

    async def scenario():
        stats = RelayStats()
        browser = FakeBrowser([b"camera", gui, b"camera 2"])
        viewer = FakeViewer([b"scene", b"update"], code=None)
        task = asyncio.create_task(relay(browser, viewer, stats))
        await asyncio.sleep(0.05)
        assert stats.open == 1
        browser.incoming.put_nowait(None)  # the tab closes
        end = await task
        return stats, browser, viewer, end

    stats, browser, viewer, end = _run(scenario())
    assert browser.sent == [b"scene", b"update"]
    assert viewer.received == [b"camera", b"camera 2"] and stats.gui_dropped == 1
    assert (end.by, end.code) == ("browser", GOING_AWAY)
    assert viewer.closed == (GOING_AWAY, "the browser left") and browser.closed is None
    assert stats.open == 0 and stats.opened == 1


def test_the_viewers_close_reaches_the_browser():
    stats = RelayStats()
    browser = FakeBrowser()
    viewer = FakeViewer([b"scene"], code=1002, reason="Version mismatch. Client: 0.1, Server: 1.1.1")
    end = _run(relay(browser, viewer, stats))
    assert browser.sent == [b"scene"]
    assert browser.closed == (1002, "Version mismatch. Client: 0.1, Server: 1.1.1") and end.by == "viewer"
    assert stats.open == 0


def test_an_abnormal_viewer_end_is_an_internal_error_for_the_browser():
    browser = FakeBrowser()
    end = _run(relay(browser, FakeViewer([], code=1006), RelayStats()))  # 1006 may not be sent on
    assert browser.closed == (INTERNAL_ERROR, "the 3-D viewer went away") and end.code == INTERNAL_ERROR


def test_a_slow_browser_holds_one_frame_and_is_closed_after_the_stall():
    stats = RelayStats()
    browser = FakeBrowser(stuck=True)
    viewer = FakeViewer(endless=True)  # viser would send 30 redraws a second
    end = _run(relay(browser, viewer, stats, stall_s=0.3))
    # The relay read the one frame it is trying to send, no more: the rest stays with
    # viser, which keeps only the newest of each update.
    assert viewer.reads == 1
    assert (end.by, end.code) == ("stall", TRY_AGAIN_LATER) and "0.3 s" in end.reason
    assert viewer.closed == (GOING_AWAY, "the browser was too slow")
    assert stats.too_slow == 1 and stats.open == 0


def test_a_fast_browser_gets_every_frame_in_order():
    frames = [b"%d" % i for i in range(500)]
    browser = FakeBrowser()
    _run(relay(browser, FakeViewer(list(frames), code=1000), RelayStats()))
    assert browser.sent == frames and browser.closed[0] == 1000


def test_a_withdrawn_access_ends_the_relay_on_both_sides():
    from backend.viewer3d.proxy import POLICY_VIOLATION

    answers = []

    async def scenario():
        allowed = {"now": True}

        async def still_allowed():
            answers.append(allowed["now"])
            return allowed["now"]

        browser, viewer, stats = FakeBrowser(), FakeViewer(code=None), RelayStats()
        task = asyncio.create_task(relay(browser, viewer, stats, still_allowed=still_allowed, recheck_s=0.05))
        await asyncio.sleep(0.2)
        assert not task.done()  # still allowed: still open
        allowed["now"] = False  # the patient is no longer shared, or the user signed out
        return await task, browser, viewer, stats

    end, browser, viewer, stats = _run(scenario())
    assert answers[0] is True and answers[-1] is False
    assert (end.by, end.code) == ("access", POLICY_VIOLATION)
    assert browser.closed == (POLICY_VIOLATION, "signed out, or no longer allowed to see this session")
    assert viewer.closed == (GOING_AWAY, "access withdrawn") and stats.open == 0


def test_a_cancel_as_a_send_completes_ends_the_relays_down_direction():
    """The relay's end cancels its directions; a cancel that comes in the very step a
    send to the browser completes must not be lost (Python 3.11's ``asyncio.wait_for``
    lost it: the direction relayed on and the relay's end waited for it forever)."""
    from backend.viewer3d.proxy import _viewer_to_browser

    async def scenario():
        me = {}

        class CancelledWhileSending(FakeBrowser):
            async def send(self, frame):
                await super().send(frame)
                me["task"].cancel()  # the access check ended the relay just now

        class FiftyFrames(FakeViewer):  # then it closes: a lost cancel fails the test, never hangs it
            async def recv(self):
                if self.reads == 50:
                    self.endless = False
                return await super().recv()

        browser, viewer = CancelledWhileSending(), FiftyFrames(endless=True, code=1000)
        me["task"] = task = asyncio.create_task(_viewer_to_browser(browser, viewer, 1.0))
        await asyncio.gather(task, return_exceptions=True)
        return task, browser

    task, browser = _run(scenario(), timeout_s=2.0)
    assert task.cancelled() and browser.sent == [b"frame 1"]
