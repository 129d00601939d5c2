"""Helpers for the router tests: certificates, the committed router configs on
loopback, Zenoh clients with a node's certificate, and bounded waits.

The routers run ``deploy/zenoh/site-<s>-router.json5`` as committed, with only
what differs per machine overridden the way ``rehab router --cfg`` (and
``zenohd --cfg``) does it: the listen port, the certificate directory and the
peer router to dial.
"""

from __future__ import annotations

import json
import shutil
import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import zenoh

from backend.deploy import acl, certs
from backend.deploy.router import load_config
from tests.conftest import ROOT

DEPLOY_ZENOH = ROOT / "deploy" / "zenoh"
SITES = tuple(acl.EXAMPLE_SITES)
BACKEND, MONITOR = "backend-1", "monitor-1"

# Positive waits are generous (a busy 2-core VM stalls for tens of ms, a TLS
# handshake under load for more); negative windows only need to be long enough
# that a message the ACL let through would have arrived.
POSITIVE_TIMEOUT_S = 15.0
NEGATIVE_WINDOW_S = 1.5
SEND_EVERY_S = 0.05


def router_file(site: str) -> Path:
    return DEPLOY_ZENOH / f"site-{site}-router.json5"


@dataclass(frozen=True)
class Pki:
    """One CA; per site a directory with ``ca.crt`` and every example node's pair."""

    root: Path

    def tls_dir(self, site: str) -> Path:
        return self.root / site

    def pair(self, site: str, name: str) -> tuple[Path, Path]:
        d = self.tls_dir(site)
        return d / f"{name}.crt", d / f"{name}.key"

    @property
    def ca_certificate(self) -> Path:
        return self.root / "ca" / "ca.crt"


def make_pki(root: Path) -> Pki:
    """The CA and the certificates of both example sites, plus a few the routers do not list."""
    pki = Pki(root)
    ca_dir = root / "ca"
    certs.init_ca(ca_dir)
    for site in SITES:
        out = pki.tls_dir(site)
        nodes = [("router", "router"), ("backend", BACKEND), ("monitor", MONITOR)]
        nodes += [("device", d) for d in acl.EXAMPLE_DEVICES]
        for role, name in nodes:
            certs.issue(ca_dir, role=role, name=name, site=site, out=out)
        shutil.copy(ca_dir / "ca.crt", out / "ca.crt")  # what a router's machine holds of the CA
    # Signed by the CA, but no router lists it.
    certs.issue(ca_dir, role="device", name="rig-9", site="a", out=pki.tls_dir("a"))
    # The same CN as site a's rig-1, from another CA.
    certs.init_ca(root / "stranger")
    certs.issue(root / "stranger", role="device", name="rig-1", site="a", out=root / "stranger")
    return pki


def router_overrides(site: str, *, port: int, tls_dir: Path, connect: list[str] | None = None) -> list[str]:
    """``KEY:VALUE`` items putting the committed config of ``site`` on this machine."""
    committed = json.loads("".join(l for l in router_file(site).read_text().splitlines(True) if not l.startswith("//")))
    items = [f"listen/endpoints:{json.dumps([f'tls/127.0.0.1:{port}'])}"]
    for key, value in committed["transport"]["link"]["tls"].items():
        if isinstance(value, str) and value.startswith(acl.EXAMPLE_TLS_DIR + "/"):
            items.append(f"transport/link/tls/{key}:{json.dumps(str(tls_dir / Path(value).name))}")
    if "connect" in committed:
        items.append(f"connect/endpoints:{json.dumps(connect or [])}")
    return items


class Site:
    """A router of the committed config on a loopback port, and its clients.

    With ``open_router=False`` the router is someone else's (a ``rehab router``
    process) and only clients are made.
    """

    def __init__(self, name: str, *, port: int, pki: Pki, stack: ExitStack, connect: list[str] | None = None,
                 open_router: bool = True):
        self.name, self.port, self.pki, self._stack = name, port, pki, stack
        if open_router:
            config = load_config(router_file(name), router_overrides(name, port=port, tls_dir=pki.tls_dir(name), connect=connect))
            router = zenoh.open(config)
            stack.callback(router.close)  # runs after the clients' closes (LIFO)

    @property
    def endpoint(self) -> str:
        return f"tls/127.0.0.1:{self.port}"

    def client_config(self, certificate: Path | None, key: Path | None, ca: Path | None = None) -> zenoh.Config:
        cfg = acl.client_config(connect=[self.endpoint], ca_certificate=str(ca or self.pki.ca_certificate),
                                certificate=None if certificate is None else str(certificate),
                                private_key=None if key is None else str(key))
        return zenoh.Config.from_json5(json.dumps(cfg))

    def client(self, name: str, *, site: str | None = None) -> zenoh.Session:
        """A Zenoh client of this router with the certificate of ``name`` (of ``site``, default this one)."""
        session = zenoh.open(self.client_config(*self.pki.pair(site or self.name, name)))
        self._stack.callback(session.close)
        return session


class Inbox:
    """Payloads that reach a subscriber (or a liveliness subscriber), thread-safe."""

    def __init__(self, session: zenoh.Session, key_expr: str, *, liveliness: bool = False):
        self._cond = threading.Condition()
        self.samples: list[tuple[str, bytes]] = []
        if liveliness:
            self._sub = session.liveliness().declare_subscriber(key_expr, self._on_sample, history=True)
        else:
            self._sub = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._cond:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))
            self._cond.notify_all()

    def payloads(self) -> list[bytes]:
        with self._cond:
            return [p for _, p in self.samples]

    def keys(self) -> set[str]:
        with self._cond:
            return {k for k, _ in self.samples}

    def has(self, payload: bytes) -> bool:
        return payload in self.payloads()

    def wait_keys(self, key: str, timeout_s: float = POSITIVE_TIMEOUT_S) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: any(k == key for k, _ in self.samples), timeout=timeout_s)


def keep_sending(send: Callable[[], object], until: Callable[[], bool], timeout_s: float = POSITIVE_TIMEOUT_S) -> bool:
    """Call ``send`` every few tens of ms until ``until()`` holds; False at the timeout.

    Routes come up asynchronously (declarations travel through the router), so a
    positive check sends until the message is seen rather than once.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        send()
        if until():
            return True
        time.sleep(SEND_EVERY_S)
    return until()


def send_for(send: Callable[[], object], window_s: float = NEGATIVE_WINDOW_S) -> int:
    """Call ``send`` every few tens of ms for ``window_s``; the number of calls."""
    deadline, n = time.monotonic() + window_s, 0
    while time.monotonic() < deadline:
        send()
        n += 1
        time.sleep(SEND_EVERY_S)
    return n


def replies(session: zenoh.Session, key_expr: str, timeout_s: float) -> list[bytes]:
    """Payloads of the replies to a ``get`` (errors and nothing give ``[]``)."""
    return [r.ok.payload.to_bytes() for r in session.get(key_expr, timeout=timeout_s) if r.ok is not None]
