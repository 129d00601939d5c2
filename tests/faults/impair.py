"""An impairing UDP relay: a lossy, reordering, duplicating link for Zenoh's UDP transport.

A device node that is a Zenoh *client* over ``udp/`` reaches its router only
through this relay, so every state frame it sends and every command it gets
crosses it. Each datagram, per direction, is dropped with probability
``loss``, sent twice with probability ``duplicate``, or held back and sent
after the next one with probability ``reorder``; a *delay spike* holds the
datagrams to the device (its commands) for ``spike_s`` and then lets them go in
order, late.
A Zenoh datagram carries one or a few messages (the state publisher is
``express``: one frame per datagram), so this is loss, reordering and
duplication of frames as the link makes them.
"""

from __future__ import annotations

import random
import select
import socket
import threading
import time
from dataclasses import dataclass, field

from hardware.realtime import ZENOH_PRIORITY, make_current_thread_realtime

__all__ = ["Impairment", "ImpairingUdpRelay"]


@dataclass
class Impairment:
    """What the relay does to each datagram (probabilities per datagram, per direction)."""

    loss: float = 0.0
    reorder: float = 0.0
    duplicate: float = 0.0
    spike_every_s: float | None = None  # a delay spike this often ...
    spike_s: float = 0.0  # ... holding the datagrams to the device this long


@dataclass
class DirectionCounters:
    received: int = 0
    sent: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    delayed: int = 0  # held by a delay spike


@dataclass
class _Direction:
    random: random.Random  # its own: the n-th datagram of a direction meets the same fate every run
    counters: DirectionCounters = field(default_factory=DirectionCounters)
    held: bytes | None = None  # a datagram waiting for the next one (reordering)
    spike_until: float = 0.0
    next_spike: float = 0.0
    queue: list[bytes] = field(default_factory=list)  # held by a spike


class ImpairingUdpRelay:
    """Relay UDP datagrams between one client and ``target``, impaired as told.

    Parameters
    ----------
    target : tuple of (str, int)
        The router's UDP listener.
    seed : int
        For the random choices, one stream per direction (the timing of a loaded
        machine is not seeded).
    """

    def __init__(self, target: tuple[str, int], *, seed: int = 0):
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind(("127.0.0.1", 0))
        self.port = self._front.getsockname()[1]
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.connect(target)
        self._client: tuple[str, int] | None = None
        self._impairment = Impairment()
        self._lock = threading.Lock()
        self._to_router = _Direction(random.Random(seed))
        self._to_client = _Direction(random.Random(seed + 1))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="impairing-relay", daemon=True)
        self._thread.start()

    @property
    def endpoint(self) -> str:
        """The Zenoh endpoint a device connects to, ``udp/127.0.0.1:PORT``."""
        return f"udp/127.0.0.1:{self.port}"

    def impair(self, impairment: Impairment) -> None:
        """From now on, treat datagrams so (``Impairment()``: a clean link)."""
        now = time.monotonic()
        with self._lock:
            self._impairment = impairment
            for d in (self._to_router, self._to_client):
                d.next_spike = now + (impairment.spike_every_s or 0.0)

    def counters(self) -> dict[str, DirectionCounters]:
        """Per direction: ``device_to_router`` (states) and ``router_to_device`` (commands)."""
        with self._lock:
            return {"device_to_router": DirectionCounters(**vars(self._to_router.counters)),
                    "router_to_device": DirectionCounters(**vars(self._to_client.counters))}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._front.close()
        self._back.close()

    # -- the relay's thread -------------------------------------------------------
    def _send(self, d: _Direction, data: bytes) -> None:
        try:
            if d is self._to_client:
                if self._client is not None:
                    self._front.sendto(data, self._client)
            else:
                self._back.send(data)
            d.counters.sent += 1
        except OSError:  # the router is gone for a moment: a lost datagram like any other
            d.counters.dropped += 1

    def _pass(self, d: _Direction, data: bytes, now: float) -> None:
        imp = self._impairment
        d.counters.received += 1
        if imp.spike_every_s and d is self._to_client and now >= d.next_spike:
            d.spike_until, d.next_spike = now + imp.spike_s, now + imp.spike_every_s
        if now < d.spike_until:
            d.queue.append(data)
            d.counters.delayed += 1
            return
        r = d.random.random()
        if r < imp.loss:
            d.counters.dropped += 1
            return
        if r < imp.loss + imp.reorder and d.held is None:
            d.held = data  # goes out after the next datagram of this direction
            d.counters.reordered += 1
            return
        copies = 2 if r < imp.loss + imp.reorder + imp.duplicate else 1
        for _ in range(copies):
            self._send(d, data)
        d.counters.duplicated += copies - 1
        if d.held is not None:
            self._send(d, d.held)
            d.held = None

    def _release(self, d: _Direction, now: float) -> None:
        if d.queue and now >= d.spike_until:
            for data in d.queue:
                self._send(d, data)
            d.queue.clear()

    def _run(self) -> None:
        # A link, not a CPU-bound process: at the priority of Zenoh's own threads, so a
        # busy machine does not add delays of its own to the ones asked for.
        make_current_thread_realtime(ZENOH_PRIORITY)
        while not self._stop.is_set():
            readable, _, _ = select.select([self._front, self._back], [], [], 0.001)
            now = time.monotonic()
            with self._lock:
                for sock in readable:
                    try:
                        data, addr = sock.recvfrom(65536)
                    except OSError:  # e.g. ICMP port unreachable while the router restarts
                        continue
                    if sock is self._front:
                        self._client = addr
                        self._pass(self._to_router, data, now)
                    else:
                        self._pass(self._to_client, data, now)
                for d in (self._to_router, self._to_client):
                    self._release(d, now)
