"""Zenoh session configuration shared by device nodes, backends and tests.

Multicast scouting is always off: the console must not send traffic beyond the
endpoints it is configured with (loopback by default).
"""

from __future__ import annotations

import json

import zenoh

__all__ = ["DEFAULT_ROUTER_ENDPOINT", "make_config"]

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"


def make_config(
    *, mode: str, listen: list[str] | None = None, connect: list[str] | None = None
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
    """
    if mode not in ("router", "peer", "client"):
        raise ValueError(f"unknown zenoh mode {mode!r}")
    # Zenoh's own log (links opened and closed, frames dropped) goes to stderr only when
    # RUST_LOG asks for it, e.g. RUST_LOG=zenoh_transport=debug; otherwise it stays silent.
    zenoh.try_init_log_from_env()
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
        # Redial a lost router at least once a second (Zenoh's default backs off to 4 s):
        # a device is back online about a second after its router returns.
        config.insert_json5("connect/retry", "{period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2}")
    return config
