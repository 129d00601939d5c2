"""Zenoh session configuration shared by device nodes, backends and tests.

Multicast scouting is always off: the console must not send traffic beyond the
endpoints it is configured with (loopback by default).

Mutual TLS
----------
A node of a router mesh (``deploy/README.md``) presents its certificate to its
site's router: :func:`make_config` with ``tls=TlsFiles(...)``.  Without an
explicit ``tls`` it reads the ``REHAB_ZENOH_TLS_CA``, ``REHAB_ZENOH_TLS_CERT``
and ``REHAB_ZENOH_TLS_KEY`` environment variables (:func:`tls_from_env`).  That
is how a backend's children get the backend's certificate: session workers,
recorders and the 3-D viewer build their own configs in their own processes, and
inherit the web process's environment, so setting the variables once covers every
Zenoh session of the node.

Over TLS a node is always a Zenoh *client* of its router: the router's access
control guards the links to the router only, and peers would link to each other
past it.  So ``mode="peer"`` becomes ``"client"`` (the session worker asks for a
peer, for direct links on one machine), and ``mode="router"`` is refused (a
router's TLS is in its own config file, ``rehab router --config``).
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from typing import Mapping

import zenoh

__all__ = ["DEFAULT_ROUTER_ENDPOINT", "FROM_ENV", "TLS_ENV", "TlsFiles", "make_config", "tls_client_config", "tls_from_env"]

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"

#: The environment variables of :func:`tls_from_env`: root CA, certificate, private key.
TLS_ENV = ("REHAB_ZENOH_TLS_CA", "REHAB_ZENOH_TLS_CERT", "REHAB_ZENOH_TLS_KEY")

#: ``make_config(tls=FROM_ENV)``, the default: the TLS files named by :data:`TLS_ENV`, if any.
FROM_ENV = "env"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TlsFiles:
    """A node's TLS files (PEM): the CA that signed the router, and its own pair.

    Parameters
    ----------
    ca : str
        Root CA certificate the router's certificate must verify against.
    certificate, private_key : str or None
        The node's own (``rehab certs issue``), both or neither; a router with
        mutual TLS refuses a node without one.

    Examples
    --------
    >>> TlsFiles("ca.crt", "rig-1.crt", None)
    Traceback (most recent call last):
    ...
    ValueError: a TLS certificate needs its private key and the other way round
    """

    ca: str
    certificate: str | None = None
    private_key: str | None = None

    def __post_init__(self) -> None:
        if not self.ca:
            raise ValueError("TLS needs the root CA certificate")
        if (self.certificate is None) != (self.private_key is None):
            raise ValueError("a TLS certificate needs its private key and the other way round")

    def check(self) -> None:
        """Raise :class:`FileNotFoundError` naming the first file that is missing.

        Zenoh's own error for a missing file does not say which one.
        """
        for path in (self.ca, self.certificate, self.private_key):
            if path is not None and not os.path.isfile(path):
                raise FileNotFoundError(f"TLS file {path} not found")


def tls_from_env(environ: Mapping[str, str] | None = None) -> TlsFiles | None:
    """The TLS files named by ``REHAB_ZENOH_TLS_CA``, ``_CERT`` and ``_KEY``; None if none is set.

    Relative paths are made absolute here, so a child started in another
    directory reads the same files.

    Parameters
    ----------
    environ : mapping, optional
        Defaults to :data:`os.environ`.

    Raises
    ------
    ValueError
        If a certificate or key is set without the CA, or one without the other.

    Examples
    --------
    >>> tls_from_env({}) is None
    True
    >>> tls_from_env({"REHAB_ZENOH_TLS_CA": "/etc/rehab/tls/ca.crt"})
    TlsFiles(ca='/etc/rehab/tls/ca.crt', certificate=None, private_key=None)
    """
    environ = os.environ if environ is None else environ
    ca, certificate, key = (os.path.abspath(environ[name]) if environ.get(name) else None for name in TLS_ENV)
    if ca is None and certificate is None and key is None:
        return None
    if ca is None:
        raise ValueError("REHAB_ZENOH_TLS_CERT and REHAB_ZENOH_TLS_KEY need REHAB_ZENOH_TLS_CA (the root CA certificate)")
    if (certificate is None) != (key is None):
        raise ValueError("REHAB_ZENOH_TLS_CERT and REHAB_ZENOH_TLS_KEY go together")
    return TlsFiles(ca, certificate, key)


def _reconnect(config: zenoh.Config) -> None:
    config.insert_json5("connect/exit_on_failure", "false")
    # Redial a lost router at least once a second (Zenoh's default backs off to 4 s):
    # a device is back online about a second after its router returns.
    config.insert_json5("connect/retry", "{period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2}")


def tls_client_config(*, connect, ca_certificate: str, certificate: str | None, private_key: str | None) -> dict:
    """A Zenoh *client*'s config (a JSON-ready dict) for a router of the mesh, with its certificate.

    Parameters
    ----------
    connect : sequence of str
        The router's endpoints, ``tls/host:port``.
    ca_certificate : str
        The CA that signed the router's certificate.
    certificate, private_key : str or None
        The node's own (``rehab certs issue``); ``None`` for none (the router
        then refuses the link).
    """
    tls: dict = {"root_ca_certificate": ca_certificate, "verify_name_on_connect": True}
    if certificate is not None:
        # On a client, enable_mtls means "present my certificate".
        tls.update(enable_mtls=True, connect_certificate=certificate, connect_private_key=private_key)
    return {
        "mode": "client",
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls}, "shared_memory": {"enabled": False}},  # see zenoh_config
    }


def _tls_client(mode: str, listen: list[str] | None, connect: list[str] | None, tls: TlsFiles) -> zenoh.Config:
    if mode == "router":
        raise ValueError("a router's TLS is in its config file (rehab router --config), not REHAB_ZENOH_TLS_*")
    if listen:
        raise ValueError("over TLS a node is a client of its router and listens on nothing")
    if not connect:
        raise ValueError("over TLS a node connects to its site's router: give its tls/HOST:PORT endpoint")
    plain = [e for e in connect if not e.startswith("tls/")]
    if plain:
        raise ValueError(f"with TLS files every endpoint must be tls/HOST:PORT, not {plain}")
    tls.check()
    if mode == "peer":
        log.info("TLS configured: Zenoh client of %s instead of a peer (peers would link past the router's ACL)", connect)
    config = zenoh.Config.from_json5(json.dumps(tls_client_config(
        connect=connect, ca_certificate=tls.ca, certificate=tls.certificate, private_key=tls.private_key,
    )))
    _reconnect(config)
    return config


def make_config(
    *,
    mode: str,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    tls: TlsFiles | str | None = FROM_ENV,
) -> zenoh.Config:
    """Build a Zenoh config.

    Parameters
    ----------
    mode : {"router", "peer", "client"}
        With TLS, ``"peer"`` gives a client and ``"router"`` is refused (see the
        module's docstring).
    listen : list of str, optional
        Endpoints to listen on, e.g. ``["tcp/127.0.0.1:7447"]``.  A peer with
        none listens on an ephemeral loopback port only.  None with TLS.
    connect : list of str, optional
        Routers or peers to connect to; retried in the background until they
        appear, so a device node may start before its router.  With TLS, the
        site router's ``tls/HOST:PORT`` endpoints.
    tls : TlsFiles, None or FROM_ENV
        Present this certificate to the router (zenoh's ``transport/link/tls``
        with ``enable_mtls``); None for plain links; :data:`FROM_ENV` (the
        default) for :func:`tls_from_env`.

    Returns
    -------
    zenoh.Config

    Raises
    ------
    ValueError
        On an unknown mode, or TLS with a router, listen endpoints, no
        endpoint or a non-``tls/`` one.
    FileNotFoundError
        If a TLS file is missing.
    """
    if mode not in ("router", "peer", "client"):
        raise ValueError(f"unknown zenoh mode {mode!r}")
    # Zenoh's own log (links opened and closed, frames dropped) goes to stderr only when
    # RUST_LOG asks for it, e.g. RUST_LOG=zenoh_transport=debug; otherwise it stays silent.
    zenoh.try_init_log_from_env()
    if isinstance(tls, str):
        if tls != FROM_ENV:
            raise TypeError(f"tls must be TlsFiles, None or FROM_ENV, not {tls!r}")
        tls = tls_from_env()
    if tls is not None:
        return _tls_client(mode, listen, connect, tls)
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    # Zenoh's shared-memory transport is on by default ("lazy"): the first message over
    # 3 KB a process sends to a peer on this machine (a device's info reply, a worker's
    # telemetry batch) makes a runtime thread map and fill a 16 MiB pool, and a receiver
    # maps the sender's segment and faults it in. That thread inherits a real-time
    # policy from the Zenoh thread that starts it: a perf sched trace showed a device's
    # new "app-1" thread at FIFO 45 running 44 ms of page faults during its session's
    # start, and every other session's frames on that CPU waited behind it. Our frames
    # are under 200 bytes and batches a few kB: loopback TCP carries them without it.
    config.insert_json5("transport/shared_memory/enabled", "false")
    if listen is None and mode != "client":
        listen = ["tcp/127.0.0.1:0"]
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
        _reconnect(config)
    return config
