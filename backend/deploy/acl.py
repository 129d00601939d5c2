"""A site's Zenoh router config: TLS with mutual authentication and access control per role.

:func:`router_config` builds the JSON-serialisable config that ``zenohd -c`` and
``rehab router --config`` read; :func:`render` writes it as JSON5 (plain JSON with
a comment header).  ``python -m backend.deploy.acl --site a --device rig-1 ...``
prints one for a site.  ``deploy/zenoh/site-a-router.json5`` and
``site-b-router.json5`` are :func:`example_config` of ``"a"`` and ``"b"``, and a test
checks that they still are.

Who may do what
---------------
Subjects are the certificate common names of :mod:`backend.deploy.certs`
(``<role>:<site>:<name>``); everything not allowed below is denied
(``default_permission: "deny"``).  ``D`` is ``rehab/<site>/devices/<device_id>``.
Flows are the router's: *ingress* is what a node sends in, *egress* what the
router passes on to it.

device ``<device_id>``
    sends: puts on ``D/state``, ``D/emg``, ``D/samples``; its liveliness token
    ``D/alive``; queryables on ``D/info``, ``D/config``, ``D/claim`` and their
    replies; subscribers on ``D/command`` and ``D/estop``.  Receives: puts on
    ``D/command`` and ``D/estop``, queries on ``D/info``, ``D/config`` and
    ``D/claim`` (the arbiter of who controls it).
    Nothing of another device, nothing of any session.
backend (of the site)
    sends: ``command`` and ``estop`` to the site's devices, queries to their
    ``info``, ``config`` and ``claim``, puts under ``rehab/<site>/sessions/**`` (telemetry,
    events), the ``control`` queryables of its sessions and their replies,
    queries to any site's session ``control`` (``rehab/*/sessions/<id>/control``:
    the asker knows the session, not its site).  Receives: the site's devices'
    ``state``, ``emg``, ``samples``, ``command`` and ``estop`` (the recorder),
    liveliness and replies; any site's session keys (a backend of site b
    watches and stops a session of site a: its telemetry, events and
    ``control``); queries on ``rehab/*/sessions/*/control``, which reach only the
    queryables it declared, its own site's.
monitor
    sends nothing but its subscriptions; receives session ``telemetry`` and
    device liveliness, of any site.  Its puts on ``command`` or ``estop`` are
    dropped at the router: stopping goes through a backend.
peer router of site ``<p>`` (the mesh)
    passes on from it: ``rehab/<p>/sessions/**`` data and control replies,
    ``rehab/<p>/devices/*/alive``, queries on ``rehab/*/sessions/*/control``
    (which reach this site's session ``control`` queryables only);
    to it: this site's session data and device liveliness, the same queries.  Device data and commands never cross
    sites.  Each router trusts a peer for that peer's own site's keys only, so
    the mesh is a full mesh (every router dials or is dialled by every other).

Zenoh's ACL, as this file relies on it (zenoh 1.x)
---------------------------------------------------
* A rule matches a message when one of its key expressions *includes* the
  message's: a subscription on ``rehab/a/devices/*/state`` needs a rule on
  ``rehab/a/devices/*/state`` (or wider), not on each device's key.  So a
  device's own subscription on another device's state is refused outright.
* Declarations are filtered like data: a subscriber, queryable, liveliness
  token or liveliness subscriber is a message of its own (``declare_subscriber``,
  ``declare_queryable``, ``liveliness_token``, ``declare_liveliness_subscriber``,
  ``liveliness_query`` for a liveliness ``get``); queries and replies too
  (``query``, ``reply``, the reply checked on its own key).
* A client's *publisher* (``declare_publisher``, as the device node and the
  session runner use) sends only once the router has declared a matching
  subscriber to it, and that declaration is an egress ``declare_subscriber``
  on the subscriber's own key expression (a backend's
  ``rehab/a/devices/*/state``).  Without that rule the publisher goes silent
  after its first put, while ``session.put`` still gets through.  Queriers
  likewise need egress ``declare_queryable``.
* A ``get`` that no permitted queryable matches ends at once with no reply.
* Each direction is its own rule: a backend's command reaches a device only if
  the backend's ingress ``put`` *and* the device's egress ``put`` allow it.
* A connection whose certificate matches no subject gets the default (deny) on
  everything; a client without a certificate does not get through mutual TLS.
* The ACL guards links to *this router* only: nodes must be Zenoh clients of
  the router (``REHAB_ZENOH_MODE=client``); peers link to each other directly,
  past any router's rules.
"""

from __future__ import annotations

import argparse
import json
import posixpath
import sys
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from backend.deploy.certs import common_name
from hardware.protocol.keys import validate_name
from hardware.zenoh_config import tls_client_config

__all__ = [
    "Grant",
    "access_control",
    "backend_grants",
    "client_config",
    "device_grants",
    "example_config",
    "example_text",
    "main",
    "monitor_grants",
    "peer_router_grants",
    "render",
    "router_config",
]

INGRESS = "ingress"
EGRESS = "egress"

# Only puts: nothing in the console deletes a key, so no role may.
_DATA = ("put",)


@dataclass(frozen=True)
class Grant:
    """One allow rule: these messages, in this flow, on these key expressions."""

    flow: str
    messages: tuple[str, ...]
    key_exprs: tuple[str, ...]


def _device(site: str, device_id: str, *topics: str) -> tuple[str, ...]:
    return tuple(f"rehab/{site}/devices/{device_id}/{t}" for t in topics)


def device_grants(site: str, device_id: str) -> list[Grant]:
    """The rules of one device's certificate: its own keys only.

    Parameters
    ----------
    site, device_id : str
        Ids of the key space.

    Returns
    -------
    list of Grant
    """
    own = lambda *topics: _device(site, device_id, *topics)  # noqa: E731
    return [
        Grant(INGRESS, _DATA, own("state", "emg", "samples")),
        Grant(INGRESS, ("liveliness_token",), own("alive")),
        Grant(INGRESS, ("declare_subscriber",), own("command", "estop")),
        Grant(INGRESS, ("declare_queryable", "reply"), own("info", "config", "claim")),
        Grant(EGRESS, ("put",), own("command", "estop")),
        Grant(EGRESS, ("query",), own("info", "config", "claim")),
        # Its publishers learn of the backends' subscriptions (rehab/<site>/devices/*/state).
        Grant(EGRESS, ("declare_subscriber",), _device(site, "*", "state", "emg", "samples")),
    ]


def backend_grants(site: str) -> list[Grant]:
    """The rules of a backend of ``site`` (the web process, its session workers, recorders)."""
    devices = lambda *topics: _device(site, "*", *topics)  # noqa: E731
    own_sessions = f"rehab/{site}/sessions/**"
    any_sessions = "rehab/*/sessions/**"
    controls = (f"rehab/{site}/sessions/*/control",)
    # A backend asks a session it does not run at whichever site runs it
    # (rehab/*/sessions/<id>/control: it knows the id, not the site). The query's
    # key has the wildcard, so its rules must too; it still reaches only the
    # queryables declared, and a backend declares its own site's only.
    any_controls = ("rehab/*/sessions/*/control",)
    return [
        Grant(INGRESS, _DATA, (*devices("command", "estop"), own_sessions)),
        Grant(INGRESS, ("declare_subscriber",), (*devices("state", "emg", "samples", "command", "estop"), any_sessions)),
        Grant(INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), devices("alive")),
        Grant(INGRESS, ("query",), (*devices("info", "config", "claim"), *any_controls)),
        Grant(INGRESS, ("declare_queryable", "reply"), controls),
        Grant(EGRESS, ("put",), (*devices("state", "emg", "samples", "command", "estop"), any_sessions)),
        Grant(EGRESS, ("liveliness_token",), devices("alive")),
        Grant(EGRESS, ("reply",), (*devices("info", "config", "claim"), *any_controls)),
        Grant(EGRESS, ("query",), any_controls),
        # Its publishers and queriers learn whom they reach.
        Grant(EGRESS, ("declare_subscriber",), (*devices("command", "estop"), any_sessions)),
        Grant(EGRESS, ("declare_queryable",), (*devices("info", "config", "claim"), *any_controls)),
    ]


def monitor_grants() -> list[Grant]:
    """The rules of a monitor: subscribe to session telemetry and device liveliness, nothing else."""
    telemetry = ("rehab/*/sessions/*/telemetry",)
    alive = ("rehab/*/devices/*/alive",)
    return [
        Grant(INGRESS, ("declare_subscriber",), telemetry),
        Grant(INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), alive),
        Grant(EGRESS, ("put",), telemetry),
        Grant(EGRESS, ("liveliness_token",), alive),
    ]


def peer_router_grants(site: str, peer_site: str) -> list[Grant]:
    """The rules of the link to the router of ``peer_site``, on the router of ``site``.

    The peer is trusted for its own site's sessions and liveliness only, and gets
    this site's; device data and commands stay in their site.
    """
    ours, theirs = f"rehab/{site}/sessions", f"rehab/{peer_site}/sessions"
    # Declarations carry the subscriber's own key expression (a monitor's
    # rehab/*/sessions/*/telemetry), so they are allowed for any site; so do
    # queries (a backend's rehab/*/sessions/<id>/control, the site unknown to it):
    # they reach only queryables the peer declared, its own site's.
    any_controls = "rehab/*/sessions/*/control"
    return [
        Grant(INGRESS, _DATA, (f"{theirs}/**",)),
        Grant(INGRESS, ("liveliness_token",), (f"rehab/{peer_site}/devices/*/alive",)),
        Grant(INGRESS, ("declare_queryable", "reply"), (f"{theirs}/*/control",)),
        Grant(INGRESS, ("query",), (any_controls,)),
        Grant(INGRESS, ("declare_subscriber",), ("rehab/*/sessions/**",)),
        Grant(INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), ("rehab/*/devices/*/alive",)),
        Grant(EGRESS, _DATA, (f"{ours}/**",)),
        Grant(EGRESS, ("liveliness_token",), (f"rehab/{site}/devices/*/alive",)),
        Grant(EGRESS, ("declare_queryable", "reply"), (f"{ours}/*/control",)),
        Grant(EGRESS, ("query",), (any_controls,)),
        Grant(EGRESS, ("declare_subscriber",), ("rehab/*/sessions/**",)),
        Grant(EGRESS, ("declare_liveliness_subscriber", "liveliness_query"), ("rehab/*/devices/*/alive",)),
    ]


def _rules(subject_id: str, grants: Iterable[Grant]) -> list[dict[str, Any]]:
    # The id says what the rule is for, e.g. "device-rig-1/egress/put".
    return [
        {"id": f"{subject_id}/{g.flow}/{'+'.join(g.messages)}", "permission": "allow", "flows": [g.flow],
         "messages": list(g.messages), "key_exprs": list(g.key_exprs)}
        for g in grants
    ]


def access_control(
    site: str,
    *,
    devices: Sequence[str] = (),
    backends: Sequence[str] = (),
    monitors: Sequence[str] = (),
    peers: Sequence[tuple[str, str]] = (),
) -> dict[str, Any]:
    """The ``access_control`` section of a site's router.

    Parameters
    ----------
    site : str
        This router's site.
    devices, backends, monitors : sequence of str
        Names in the certificates of the site's nodes (for a device, its id).
    peers : sequence of (site, name)
        Routers of other sites this one meshes with, by their certificates' site
        and name.

    Returns
    -------
    dict
        ``enabled``, ``default_permission: "deny"``, ``rules``, ``subjects``,
        ``policies``.

    Examples
    --------
    >>> acl = access_control("a", devices=["rig-1"], monitors=["m1"])
    >>> [s["cert_common_names"] for s in acl["subjects"]]
    [['device:a:rig-1'], ['monitor:a:m1']]
    """
    validate_name(site)
    groups: list[tuple[str, list[str], list[Grant]]] = []
    for device_id in devices:
        groups.append((f"device-{device_id}", [common_name("device", site, device_id)], device_grants(site, device_id)))
    # All backends (and all monitors) of a site have the same rights: one subject each.
    if backends:
        groups.append(("backends", [common_name("backend", site, n) for n in backends], backend_grants(site)))
    if monitors:
        groups.append(("monitors", [common_name("monitor", site, n) for n in monitors], monitor_grants()))
    for peer_site, peer_name in peers:
        if peer_site == site:
            raise ValueError(f"peer router {peer_name!r} is of this router's own site {site!r}")
        groups.append((f"router-{peer_site}", [common_name("router", peer_site, peer_name)], peer_router_grants(site, peer_site)))
    ids = [g[0] for g in groups]
    if len(set(ids)) != len(ids):
        raise ValueError(f"names listed twice: {sorted({i for i in ids if ids.count(i) > 1})}")
    rules, subjects, policies = [], [], []
    for subject_id, names, grants in groups:
        if len(set(names)) != len(names):
            raise ValueError(f"names listed twice: {sorted({n for n in names if names.count(n) > 1})}")
        subject_rules = _rules(subject_id, grants)
        rules.extend(subject_rules)
        subjects.append({"id": subject_id, "cert_common_names": names})
        policies.append({"id": subject_id, "subjects": [subject_id], "rules": [r["id"] for r in subject_rules]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def router_config(
    *,
    site: str,
    port: int,
    tls_dir: str,
    router_name: str = "router",
    host: str = "127.0.0.1",
    devices: Sequence[str] = (),
    backends: Sequence[str] = (),
    monitors: Sequence[str] = (),
    peers: Sequence[tuple[str, str]] = (),
    connect: Sequence[str] = (),
) -> dict[str, Any]:
    """A site router's config: ``tls/<host>:<port>``, mutual TLS with the CA, the site's ACL.

    Parameters
    ----------
    site : str
        The router's site.
    port : int
        TCP port it listens on.
    tls_dir : str
        Directory (on the router's machine) with ``ca.crt`` and the router's
        ``<router_name>.crt`` and ``.key`` (``rehab certs issue --role router``).
    router_name : str
        Name in the router's certificate.
    host : str
        Address it listens on.
    devices, backends, monitors, peers
        See :func:`access_control`.
    connect : sequence of str
        Endpoints of peer routers to dial (``tls/host:port``), for a mesh; the
        other side of each link lists this router in its ``peers``.

    Returns
    -------
    dict
        JSON-serialisable; :func:`render` writes it.

    Examples
    --------
    >>> cfg = router_config(site="a", port=7447, tls_dir="/etc/rehab/tls", devices=["rig-1"])
    >>> cfg["mode"], cfg["listen"]["endpoints"]
    ('router', ['tls/127.0.0.1:7447'])
    """
    if not 0 < port < 65536:
        raise ValueError(f"port {port} out of range")
    path = lambda name: posixpath.join(tls_dir, name)  # noqa: E731
    config: dict[str, Any] = {
        "mode": "router",
        "listen": {"endpoints": [f"tls/{host}:{port}"]},
        # Only the endpoints configured here: no multicast discovery on a hospital network.
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": path("ca.crt"),
                    "listen_certificate": path(f"{router_name}.crt"),
                    "listen_private_key": path(f"{router_name}.key"),
                    # The router dials its mesh peers with the same certificate.
                    "connect_certificate": path(f"{router_name}.crt"),
                    "connect_private_key": path(f"{router_name}.key"),
                    "enable_mtls": True,
                    "verify_name_on_connect": True,
                    "close_link_on_expiration": True,
                },
            },
        },
        "access_control": access_control(site, devices=devices, backends=backends, monitors=monitors, peers=peers),
    }
    if connect:
        # Redial a lost peer router at least once a second (Zenoh backs off to 4 s by default).
        config["connect"] = {
            "endpoints": list(connect),
            "exit_on_failure": False,
            "retry": {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2},
        }
    return config


#: A Zenoh *client*'s config for a router of the mesh, with its certificate: the
#: nodes' own (hardware.zenoh_config), so the tests' clients are configured as they are.
client_config = tls_client_config


#: The placeholders of the committed examples (deploy/zenoh/site-<s>-router.json5).
EXAMPLE_SITES = {"a": 7447, "b": 7448}
EXAMPLE_TLS_DIR = "/etc/rehab/tls"
EXAMPLE_DEVICES = ("rig-1", "exo-1", "cable-1")


def example_config(site: str) -> dict[str, Any]:
    """The example router of site ``"a"`` or ``"b"``: the two-site loopback mesh.

    Each site has the three simulated devices of ``rehab run`` (``rig-1``,
    ``exo-1``, ``cable-1``), ``backend-1`` and ``monitor-1``; site a listens on
    7447, site b on 7448, site b dials site a.  Certificates are read from
    ``/etc/rehab/tls``.
    """
    (other,) = (s for s in EXAMPLE_SITES if s != site)
    return router_config(
        site=site,
        port=EXAMPLE_SITES[site],
        tls_dir=EXAMPLE_TLS_DIR,
        devices=EXAMPLE_DEVICES,
        backends=("backend-1",),
        monitors=("monitor-1",),
        peers=((other, "router"),),
        # One link per pair of routers: the later site dials the earlier.
        connect=(f"tls/127.0.0.1:{EXAMPLE_SITES[other]}",) if site > other else (),
    )


def _dump(value: Any, indent: str = "") -> str:
    # JSON with lists of plain values on one line: a rule reads as one block.
    inner = indent + "  "
    if isinstance(value, dict) and value:
        items = [f"{inner}{json.dumps(k)}: {_dump(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + f"\n{indent}}}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        return "[\n" + ",\n".join(inner + _dump(v, inner) for v in value) + f"\n{indent}]"
    return json.dumps(value)


def render(config: dict[str, Any], *, header: str = "") -> str:
    """The config as JSON5 text: JSON, with ``header`` as ``//`` comment lines.

    Examples
    --------
    >>> print(render({"mode": "router", "listen": {"endpoints": ["tls/127.0.0.1:7447"]}}, header="A router."), end="")
    // A router.
    {
      "mode": "router",
      "listen": {
        "endpoints": ["tls/127.0.0.1:7447"]
      }
    }
    """
    lines = [f"// {line}".rstrip() for line in header.splitlines()]
    return "\n".join([*lines, _dump(config)]) + "\n"


def example_text(site: str) -> str:
    """The text of ``deploy/zenoh/site-<site>-router.json5``."""
    header = (
        f"Site {site}'s Zenoh router: mutual TLS and access control per role.\n"
        "Generated by `python -m backend.deploy.acl --example " + site + "` (backend/deploy/acl.py);\n"
        "a test checks this file is still its output, so edit the function, not this file.\n"
        "Run: `rehab router --config site-" + site + "-router.json5` or `zenohd -c site-" + site + "-router.json5`.\n"
        "Placeholders: /etc/rehab/tls (ca.crt, router.crt, router.key), the 127.0.0.1 ports,\n"
        "the device ids, backend-1 and monitor-1. Make your site's with\n"
        "`python -m backend.deploy.acl --site S --port P --device ID ... --backend N --monitor N`."
    )
    return render(example_config(site), header=header)


def main(argv: list[str] | None = None) -> int:
    """``python -m backend.deploy.acl``: print a site's router config (JSON5) on standard output."""
    parser = argparse.ArgumentParser(prog="python -m backend.deploy.acl", description="print a site's Zenoh router config")
    parser.add_argument("--example", choices=sorted(EXAMPLE_SITES), help="print the committed example of this site")
    parser.add_argument("--site")
    parser.add_argument("--port", type=int, default=7447)
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--tls-dir", default=EXAMPLE_TLS_DIR)
    parser.add_argument("--router-name", default="router")
    parser.add_argument("--device", action="append", default=[], help="device id (repeatable)")
    parser.add_argument("--backend", action="append", default=[], help="backend certificate name (repeatable)")
    parser.add_argument("--monitor", action="append", default=[], help="monitor certificate name (repeatable)")
    parser.add_argument("--peer", action="append", default=[], metavar="SITE:NAME", help="a peer router's certificate site and name")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="a peer router to dial")
    args = parser.parse_args(argv)
    if args.example:
        sys.stdout.write(example_text(args.example))
        return 0
    if not args.site:
        parser.error("--site is required (or --example)")
    try:
        peers = [tuple(p.split(":", 1)) for p in args.peer]
        if any(len(p) != 2 for p in peers):
            raise ValueError("--peer expects SITE:NAME")
        config = router_config(site=args.site, port=args.port, tls_dir=args.tls_dir, router_name=args.router_name,
                               host=args.host, devices=args.device, backends=args.backend, monitors=args.monitor,
                               peers=peers, connect=args.connect)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    sys.stdout.write(render(config, header=f"Site {args.site}'s Zenoh router (python -m backend.deploy.acl)."))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
