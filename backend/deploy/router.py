"""``rehab router --config FILE``: a Zenoh router from the JSON5 that ``zenohd`` reads.

zenohd ships as Rust source only; the ``eclipse-zenoh`` wheel the console already
uses runs the same router (TLS, mutual TLS, access control) in-process, so a
machine without zenohd runs ``rehab router --config deploy/zenoh/site-a-router.json5``
instead of ``zenohd -c deploy/zenoh/site-a-router.json5``.  ``--cfg KEY:VALUE``
overrides one key as zenohd's ``--cfg`` does, e.g.
``--cfg 'listen/endpoints:["tls/0.0.0.0:7447"]'``.

It prints one line once it listens, ``zenoh router <zid> up, listening on
[...endpoints]``, and runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path

import zenoh

from hardware.realtime import ROUTER_PRIORITY, promote_zenoh_threads
from hardware.signals import set_on_signals

__all__ = ["add_arguments", "load_config", "main", "run", "serve"]


def load_config(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> zenoh.Config:
    """Read a router config, apply ``KEY:VALUE`` overrides, and check it is a router's.

    Parameters
    ----------
    path : path
        A Zenoh JSON5 config file (as ``zenohd -c`` takes).
    overrides : sequence of str
        ``KEY:VALUE`` items, ``KEY`` a path such as ``listen/endpoints`` and
        ``VALUE`` JSON5, applied in order.

    Returns
    -------
    zenoh.Config

    Raises
    ------
    ValueError
        If an override has no ``:``, or the config's mode is not ``"router"``.
    zenoh.ZError
        If the file or a value is not a valid Zenoh config.
    """
    config = zenoh.Config.from_file(str(path))
    for item in overrides:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ValueError(f"--cfg expects KEY:VALUE, got {item!r}")
        config.insert_json5(key, value)
    mode = json.loads(config.get_json("mode"))
    # A file without a mode would open a peer, which routes nothing for clients.
    if mode != "router":
        raise ValueError(f"{path}: mode is {mode!r}; a router config needs mode: \"router\"")
    return config


def serve(config: zenoh.Config, stop: threading.Event, *, announce=print) -> None:
    """Open the router, announce it, and keep it open until ``stop`` is set.

    Parameters
    ----------
    config : zenoh.Config
        A router config (:func:`load_config`).
    stop : threading.Event
        Set it to close the router.
    announce : callable
        Called once with the "up" line, after the listeners are bound.
    """
    endpoints = json.loads(config.get_json("listen/endpoints"))
    if isinstance(endpoints, dict):  # Zenoh's default: one list per mode
        endpoints = endpoints.get("router", [])
    session = zenoh.open(config)
    # It routes the frames of its site's devices (all clients): real-time below the
    # loops' own Zenoh threads, as the backend's embedded router (hardware.realtime).
    promote_zenoh_threads(priority=ROUTER_PRIORITY)
    try:
        announce(f"zenoh router {session.zid()} up, listening on {json.dumps(endpoints)}")
        stop.wait()
    finally:
        session.close()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--config`` and ``--cfg`` to the ``rehab router`` parser."""
    parser.add_argument("--config", required=True, type=Path, help="Zenoh JSON5 router config (as zenohd -c)")
    parser.add_argument("--cfg", action="append", default=[], metavar="KEY:VALUE",
                        help="override one key, VALUE in JSON5 (repeatable), as zenohd --cfg")


def run(args: argparse.Namespace) -> int:
    """Run the router until SIGTERM or SIGINT; 0 then, 2 on a bad config."""
    # RUST_LOG=zenoh=debug (or =info) shows links opening and ACL decisions.
    zenoh.try_init_log_from_env()
    try:
        config = load_config(args.config, args.cfg)
    except (ValueError, zenoh.ZError) as exc:
        print(f"rehab router: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    set_on_signals(stop)  # a second signal during the first must not deadlock
    try:
        serve(config, stop, announce=lambda line: print(line, flush=True))
    except zenoh.ZError as exc:  # e.g. the port is taken, a certificate is missing
        print(f"rehab router: {exc}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m backend.deploy.router``: the same as ``rehab router``."""
    parser = argparse.ArgumentParser(prog="rehab router", description=__doc__.split("\n", 1)[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
