"""Zenoh session configuration shared by device nodes, backends and tests.

Multicast scouting is always off: the console must not send traffic beyond the
endpoints it is configured with (loopback by default).
"""

from __future__ import annotations

import json
import socket

import zenoh

__all__ = ["DEFAULT_ROUTER_ENDPOINT", "make_config", "free_loopback_endpoint"]

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"


def make_config(
    *, mode: str, listen: list[str] | None = None, connect: list[str] | None = None, peer_links: str = "gossip"
) -> zenoh.Config:
    """Build a Zenoh config.

    Parameters
    ----------
    mode : {"router", "peer", "client"}
    listen : list of str, optional
        Endpoints to listen on, e.g. ``["tcp/127.0.0.1:7447"]``.  A peer with
        none listens on an ephemeral loopback port only.
    connect : list of str, optional
        Routers or peers to connect to; retried in the background until they
        appear, so a device node may start before its router.
    peer_links : {"gossip", "accept", "configured"}
        Which links to other peers a peer opens. ``"gossip"`` (Zenoh's
        default): to every peer the router tells it of. ``"accept"`` (a device
        node): none of its own, only those others open to it. ``"configured"``
        (a session worker): only to its ``connect`` endpoints (its router and
        its device). Each link a peer opens also costs the other end time, and
        two peers that dial each other at once race; so only a worker dials,
        only its own device.
    """
    if mode not in ("router", "peer", "client"):
        raise ValueError(f"unknown zenoh mode {mode!r}")
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    if listen is None and mode != "client":
        listen = ["tcp/127.0.0.1:0"]
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
        config.insert_json5("connect/exit_on_failure", "false")
    if peer_links == "accept":
        config.insert_json5("scouting/gossip/autoconnect", json.dumps({"router": [], "peer": ["router"]}))
    elif peer_links == "configured":
        config.insert_json5("scouting/gossip/enabled", "false")
    elif peer_links != "gossip":
        raise ValueError(f"unknown peer_links {peer_links!r}")
    return config


def free_loopback_endpoint() -> str:
    """A TCP endpoint on a free loopback port, for a node that says where it listens."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"
