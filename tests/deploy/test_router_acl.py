"""Access control of the committed site routers, over real TLS sessions on loopback.

Each negative check runs after a positive control on the same subscriber (the
route is up, so silence means the router dropped the message), and each test
has its own router on a free port.
"""

from __future__ import annotations

from contextlib import ExitStack

import pytest
import zenoh

from tests.conftest import free_port
from tests.deploy.zenoh_mesh import (
    BACKEND,
    MONITOR,
    POSITIVE_TIMEOUT_S,
    Inbox,
    Site,
    keep_sending,
    make_pki,
    replies,
    send_for,
)

RIG = "rehab/a/devices/rig-1"
EXO = "rehab/a/devices/exo-1"
TELEMETRY = "rehab/a/sessions/s-1/telemetry"


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    return make_pki(tmp_path_factory.mktemp("pki"))


@pytest.fixture
def site_a(pki):
    with ExitStack() as stack:
        yield Site("a", port=free_port(), pki=pki, stack=stack)


def test_client_without_certificate_gets_nothing(site_a, pki):
    # Mutual TLS refuses the link, so the client has no session at all: open fails at once.
    with pytest.raises(zenoh.ZError):
        zenoh.open(site_a.client_config(None, None))
    # Neither does a certificate of another CA, with a CN the router lists.
    with pytest.raises(zenoh.ZError):
        zenoh.open(site_a.client_config(pki.root / "stranger" / "rig-1.crt", pki.root / "stranger" / "rig-1.key"))
    # Nor plain TCP on the TLS port.
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh.Config.from_json5(
            f'{{mode: "client", connect: {{endpoints: ["tcp/127.0.0.1:{site_a.port}"]}}, scouting: {{multicast: {{enabled: false}}}}}}'
        ))
    # Control: the same router and CA, with a certificate.
    site_a.client("rig-1")


def test_certificate_the_router_does_not_list_gets_nothing(site_a):
    rig, backend, monitor = site_a.client("rig-1"), site_a.client(BACKEND), site_a.client(MONITOR)
    stranger = site_a.client("rig-9")  # signed by the CA, named in no rule
    other_site = site_a.client("rig-1", site="b")  # device:b:rig-1: same device id, other site
    commands = Inbox(rig, f"{RIG}/command")
    at_monitor = Inbox(monitor, "rehab/a/sessions/*/telemetry")
    at_stranger = Inbox(stranger, "rehab/a/sessions/*/telemetry")
    at_other_site = Inbox(other_site, f"{RIG}/state")
    at_backend = Inbox(backend, "rehab/a/devices/*/state")
    telemetry = backend.declare_publisher(TELEMETRY)
    state = rig.declare_publisher(f"{RIG}/state")
    assert keep_sending(lambda: telemetry.put(b"t"), until=lambda: at_monitor.has(b"t"))
    assert keep_sending(lambda: state.put(b"s"), until=lambda: at_backend.has(b"s"))
    assert keep_sending(lambda: backend.put(f"{RIG}/command", b"c"), until=lambda: commands.has(b"c"))

    def forge():
        for session in (stranger, other_site):
            session.put(f"{RIG}/command", b"forged")
            session.put(f"{RIG}/estop", b"forged")
        telemetry.put(b"t")
        state.put(b"s")

    send_for(forge)
    assert not commands.has(b"forged")
    assert at_stranger.payloads() == [] and at_other_site.payloads() == []


def test_device_state_reaches_backend_and_backend_commands_reach_device(site_a):
    """Positive controls: what the negative tests expect to be dropped does flow between the right roles."""
    rig, backend = site_a.client("rig-1"), site_a.client(BACKEND)
    states = Inbox(backend, "rehab/a/devices/*/state")
    alive = Inbox(backend, "rehab/a/devices/*/alive", liveliness=True)
    commands, estops = Inbox(rig, f"{RIG}/command"), Inbox(rig, f"{RIG}/estop")
    # The device node's way: publishers, a token, a queryable.
    state = rig.declare_publisher(f"{RIG}/state")
    token = rig.liveliness().declare_token(f"{RIG}/alive")  # held: a token no one holds is undeclared at once
    rig.declare_queryable(f"{RIG}/info", lambda query: query.reply(query.key_expr, b"info of rig-1"))
    assert keep_sending(lambda: state.put(b"s"), until=lambda: states.has(b"s"))
    assert alive.wait_keys(f"{RIG}/alive")
    # The session runner's way: a publisher for commands; the web process's: a put for the e-stop.
    command = backend.declare_publisher(f"{RIG}/command")
    assert keep_sending(lambda: command.put(b"c"), until=lambda: commands.has(b"c"))
    assert keep_sending(lambda: backend.put(f"{RIG}/estop", b"e"), until=lambda: estops.has(b"e"))
    assert keep_sending(lambda: None, until=lambda: replies(backend, f"{RIG}/info", 1.0) == [b"info of rig-1"])


def test_device_cannot_receive_another_devices_state(site_a):
    rig, exo, backend = site_a.client("rig-1"), site_a.client("exo-1"), site_a.client(BACKEND)
    at_backend = Inbox(backend, "rehab/a/devices/*/state")
    at_exo = Inbox(exo, f"{RIG}/state")
    at_exo_wildcard = Inbox(exo, "rehab/a/devices/*/state")
    at_exo_everything = Inbox(exo, "**")
    state = rig.declare_publisher(f"{RIG}/state")
    assert keep_sending(lambda: state.put(b"s"), until=lambda: at_backend.has(b"s"))
    send_for(lambda: state.put(b"s"))
    assert at_exo.payloads() == [] and at_exo_wildcard.payloads() == [] and at_exo_everything.payloads() == []


def test_device_cannot_query_another_devices_info(site_a):
    rig, exo, backend = site_a.client("rig-1"), site_a.client("exo-1"), site_a.client(BACKEND)
    rig.declare_queryable(f"{RIG}/info", lambda query: query.reply(query.key_expr, b"info of rig-1"))
    assert keep_sending(lambda: None, until=lambda: replies(backend, f"{RIG}/info", 1.0) == [b"info of rig-1"])
    assert replies(exo, f"{RIG}/info", 1.5) == []


def test_device_cannot_command_another_device(site_a):
    rig, exo, backend = site_a.client("rig-1"), site_a.client("exo-1"), site_a.client(BACKEND)
    commands, estops = Inbox(exo, f"{EXO}/command"), Inbox(exo, f"{EXO}/estop")
    assert keep_sending(lambda: backend.put(f"{EXO}/command", b"c"), until=lambda: commands.has(b"c"))
    assert keep_sending(lambda: backend.put(f"{EXO}/estop", b"e"), until=lambda: estops.has(b"e"))
    forged = rig.declare_publisher(f"{EXO}/command")

    def forge():
        forged.put(b"forged")
        rig.put(f"{EXO}/command", b"forged")
        rig.put(f"{EXO}/estop", b"forged")

    send_for(forge)
    assert not commands.has(b"forged") and not estops.has(b"forged")


def test_monitor_receives_telemetry_but_its_command_and_estop_reach_no_device(site_a):
    rig, backend, monitor = site_a.client("rig-1"), site_a.client(BACKEND), site_a.client(MONITOR)
    other_monitor = site_a.client(MONITOR)  # a session's own puts reach its own subscribers unrouted
    commands, estops = Inbox(rig, f"{RIG}/command"), Inbox(rig, f"{RIG}/estop")
    telemetry = Inbox(monitor, "rehab/a/sessions/*/telemetry")
    telemetry_elsewhere = Inbox(other_monitor, "rehab/a/sessions/*/telemetry")
    alive = Inbox(monitor, "rehab/*/devices/*/alive", liveliness=True)
    device_state = Inbox(monitor, f"{RIG}/state")
    token = rig.liveliness().declare_token(f"{RIG}/alive")  # held: a token no one holds is undeclared at once
    telemetry_pub, state = backend.declare_publisher(TELEMETRY), rig.declare_publisher(f"{RIG}/state")
    backend_states = Inbox(backend, "rehab/a/devices/*/state")
    assert keep_sending(lambda: telemetry_pub.put(b"t"), until=lambda: telemetry.has(b"t") and telemetry_elsewhere.has(b"t"))
    assert alive.wait_keys(f"{RIG}/alive")
    assert keep_sending(lambda: backend.put(f"{RIG}/command", b"c"), until=lambda: commands.has(b"c"))
    assert keep_sending(lambda: backend.put(f"{RIG}/estop", b"e"), until=lambda: estops.has(b"e"))
    assert keep_sending(lambda: state.put(b"s"), until=lambda: backend_states.has(b"s"))
    monitor_command = monitor.declare_publisher(f"{RIG}/command")

    def misuse():
        monitor_command.put(b"from monitor")
        monitor.put(f"{RIG}/command", b"from monitor")
        monitor.put(f"{RIG}/estop", b"from monitor")
        monitor.put(TELEMETRY, b"from monitor")  # nor may it forge a session's telemetry
        state.put(b"s")

    send_for(misuse)
    assert not commands.has(b"from monitor") and not estops.has(b"from monitor")
    assert not telemetry_elsewhere.has(b"from monitor")
    assert device_state.payloads() == []  # device data is not for monitors
    assert replies(monitor, f"{RIG}/info", 1.0) == []


def test_peer_router_certificate_carries_only_its_own_sites_keys(site_a):
    """What a (compromised) site-b router may pass into site a: its own sessions, never a command."""
    rig, monitor = site_a.client("rig-1"), site_a.client(MONITOR)
    router_b = site_a.client("router", site="b")  # dials in with site b's router certificate
    commands = Inbox(rig, f"{RIG}/command")
    telemetry = Inbox(monitor, "rehab/*/sessions/*/telemetry")
    assert keep_sending(lambda: router_b.put("rehab/b/sessions/s-9/telemetry", b"from b"),
                        until=lambda: telemetry.has(b"from b"))

    def forge():
        router_b.put(f"{RIG}/command", b"forged")
        router_b.put(TELEMETRY, b"forged")  # site a's session keys are site a's backends'

    send_for(forge)
    assert not commands.has(b"forged") and not telemetry.has(b"forged")


def test_two_meshed_sites_share_sessions_not_devices(pki):
    with ExitStack() as stack:
        a = Site("a", port=free_port(), pki=pki, stack=stack)
        b = Site("b", port=free_port(), pki=pki, stack=stack, connect=[a.endpoint])
        rig_a, backend_a = a.client("rig-1"), a.client(BACKEND)
        backend_b, monitor_b = b.client(BACKEND), b.client(MONITOR)
        telemetry_at_b = Inbox(monitor_b, "rehab/*/sessions/*/telemetry")
        alive_at_b = Inbox(monitor_b, "rehab/*/devices/*/alive", liveliness=True)
        estops = Inbox(rig_a, f"{RIG}/estop")
        token = rig_a.liveliness().declare_token(f"{RIG}/alive")  # held: a token no one holds is undeclared at once
        # As a session's worker: it answers on the session's own key, whatever key the query had.
        backend_a.declare_queryable(TELEMETRY.replace("telemetry", "control"),
                                    lambda q: q.reply(TELEMETRY.replace("telemetry", "control"), b"stopping"))
        telemetry = backend_a.declare_publisher(TELEMETRY)
        assert keep_sending(lambda: telemetry.put(b"t"), until=lambda: telemetry_at_b.has(b"t"))
        assert alive_at_b.wait_keys(f"{RIG}/alive")
        # Stopping a remote session goes through its worker's control queryable, across the mesh.
        control = TELEMETRY.replace("telemetry", "control")
        assert keep_sending(lambda: None, until=lambda: replies(backend_b, control, 1.0) == [b"stopping"],
                            timeout_s=POSITIVE_TIMEOUT_S)
        # ... and as a backend asks it: by the session's id, at whichever site runs it.
        any_site = "rehab/*/sessions/s-1/control"
        assert keep_sending(lambda: None, until=lambda: replies(backend_b, any_site, 1.0) == [b"stopping"],
                            timeout_s=POSITIVE_TIMEOUT_S)
        assert keep_sending(lambda: backend_a.put(f"{RIG}/estop", b"local"), until=lambda: estops.has(b"local"))
        # A site-b backend never reaches a site-a device directly.
        send_for(lambda: backend_b.put(f"{RIG}/estop", b"from b"))
        assert not estops.has(b"from b")
