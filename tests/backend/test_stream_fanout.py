"""The live stream's fan-out (backend/session/views.py::_Fanout): one wake and one encoding per batch for all viewers."""

from __future__ import annotations

import asyncio
import json

import numpy as np

from backend.session import views
from backend.session.telemetry import TelemetryBuffer


class _Socket:
    """What the stream needs of a WebSocket: ``send_text``; keeps what was sent."""

    def __init__(self):
        self.sent: list[str] = []

    async def send_text(self, text: str) -> None:
        self.sent.append(text)


def test_viewers_are_woken_by_a_batch_and_share_its_encoding(monkeypatch):
    # No wake for lack of samples within the test: a wake is the batch's.
    monkeypatch.setattr(views, "SEND_INTERVAL_S", 30.0)

    async def scenario():
        buffer = TelemetryBuffer(("t_s", "x"), capacity=100)
        first, second = views._Fanout.acquire(buffer), views._Fanout.acquire(buffer)
        assert first is second and first.viewers == 2
        sockets = [_Socket(), _Socket()]
        cursors = [0, 0]
        waits = [asyncio.ensure_future(first.wait()) for _ in sockets]
        buffer.extend(np.array([[0.0, 1.0], [0.01, 2.0]]))
        await asyncio.wait_for(asyncio.gather(*waits), timeout=10.0)
        for i, socket in enumerate(sockets):
            cursors[i] = await first.send_since(socket, cursors[i], 1)
        assert cursors == [2, 2]
        assert sockets[0].sent[0] is sockets[1].sent[0]  # encoded once for both
        assert json.loads(sockets[0].sent[0]) == {"type": "telemetry", "samples": {"t_s": [0.0, 0.01], "x": [1.0, 2.0]}}
        # Nothing new: nothing sent, but still a wake after a send interval (the state and the end).
        assert await first.send_since(sockets[0], cursors[0], 1) == 2 and len(sockets[0].sent) == 1
        monkeypatch.setattr(views, "SEND_INTERVAL_S", 0.04)
        await asyncio.wait_for(first.wait(), timeout=10.0)
        first.release()
        assert id(buffer) in views._Fanout._by_buffer
        second.release()
        assert id(buffer) not in views._Fanout._by_buffer
        await asyncio.sleep(0)
        assert first._task.cancelled() or first._task.done()

    asyncio.run(scenario())


def test_a_backlog_goes_in_pieces_and_is_not_kept():
    async def scenario():
        buffer = TelemetryBuffer(("t_s",), capacity=1000)
        buffer.extend(np.arange(450.0).reshape(-1, 1))
        fanout = views._Fanout.acquire(buffer)
        try:
            socket = _Socket()
            assert await fanout.send_since(socket, 0, 1) == 450
            sizes = [len(json.loads(text)["samples"]["t_s"]) for text in socket.sent]
            assert sizes == [views.MAX_SAMPLES_PER_MESSAGE, views.MAX_SAMPLES_PER_MESSAGE, 50]
            assert fanout._texts == {}
            # One in three rows from cursor 440: 440, 443, 446, 449.
            assert await fanout.send_since(socket, 440, 3) == 452
            assert json.loads(socket.sent[-1])["samples"]["t_s"] == [440.0, 443.0, 446.0, 449.0]
        finally:
            fanout.release()

    asyncio.run(scenario())


def test_viewers_at_the_same_emg_cursors_share_one_encoding():
    from backend.emg.live import EmgRelay
    from hardware.protocol.frames import EmgFrame, encode
    from hardware.sim.emg import EmgConfig, EmgGenerator

    gen = EmgGenerator(EmgConfig(seed=3))
    relay = EmgRelay(raw_decimation=4, envelope_decimation=10)

    def feed(first_seq: int, n: int) -> None:
        for seq in range(first_seq, first_seq + n):
            relay.ingest(encode(EmgFrame(seq, 0, 1000.0, gen.generate(np.full((3, 20), 0.5)) * 1e-3)))

    async def scenario():
        fanout = views._Fanout.acquire(TelemetryBuffer(("t_s",), capacity=10))
        try:
            feed(1, 10)
            a, a_next = fanout.emg_since(relay, (0, 0))
            b, b_next = fanout.emg_since(relay, (0, 0))
            assert a is b and a_next == b_next  # encoded once for both
            # The same message as the relay's own, whichever viewer asked first.
            assert json.loads(a) == relay.message_since((0, 0))[0]
            assert fanout.emg_since(relay, a_next) == (None, a_next)  # nothing new
            feed(11, 5)
            c, c_next = fanout.emg_since(relay, a_next)  # new rows: a new encoding
            assert c is not a and abs(json.loads(c)["raw"]["t_s"][0] - json.loads(a)["raw"]["t_s"][-1] - 0.004) < 1e-9
            # A viewer behind the others gets its own rows, not theirs.
            d, d_next = fanout.emg_since(relay, (0, 0))
            assert d_next == c_next and len(json.loads(d)["raw"]["t_s"]) == 15 * 20 // 4
        finally:
            fanout.release()

    asyncio.run(scenario())


def test_the_status_is_encoded_once_a_round_for_every_viewer(monkeypatch):
    monkeypatch.setattr(views, "STATUS_INTERVAL_S", 0.05)
    monkeypatch.setattr(views, "SEND_INTERVAL_S", 0.02)

    class _Read:
        def __init__(self, n):
            self.n = n

        def model_dump(self, mode):
            return {"reads": self.n}

    class _Session:
        reads = 0

        def read(self):
            _Session.reads += 1
            return _Read(_Session.reads)

    async def scenario():
        fanout = views._Fanout.acquire(TelemetryBuffer(("t_s",), capacity=10))
        try:
            session = _Session()
            first = fanout.status_round
            texts = [fanout.status_text(session, "running") for _ in range(3)]
            assert texts[0] is texts[1] is texts[2] and _Session.reads == 1
            assert fanout.status_text(session, "stopped") != texts[0] and _Session.reads == 2  # a new state: read anew
            while fanout.status_round == first:  # the next round comes by itself, without samples
                await asyncio.wait_for(fanout.wait(), timeout=10.0)
            assert json.loads(fanout.status_text(session, "running")) == {"type": "session", "session": {"reads": 3}}
        finally:
            fanout.release()

    asyncio.run(scenario())
