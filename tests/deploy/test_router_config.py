"""The committed router configs, the config generator, and ``rehab router`` as a process."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
from contextlib import ExitStack

import pytest
import zenoh

from backend.cli import main as rehab
from backend.deploy import acl
from backend.deploy.router import load_config
from tests.conftest import ROOT, free_port
from tests.deploy.zenoh_mesh import (
    BACKEND,
    POSITIVE_TIMEOUT_S,
    Inbox,
    Site,
    keep_sending,
    make_pki,
    router_file,
    router_overrides,
)


@pytest.mark.parametrize("site", sorted(acl.EXAMPLE_SITES))
def test_committed_router_config_is_the_generators_output(site):
    # Regenerate with: python -m backend.deploy.acl --example <site> > deploy/zenoh/site-<site>-router.json5
    assert router_file(site).read_text() == acl.example_text(site)


@pytest.mark.parametrize("site", sorted(acl.EXAMPLE_SITES))
def test_committed_router_config_is_a_valid_zenoh_router_config(site):
    config = zenoh.Config.from_file(str(router_file(site)))
    assert json.loads(config.get_json("mode")) == "router"
    assert json.loads(config.get_json("access_control/default_permission")) == "deny"
    assert json.loads(config.get_json("transport/link/tls/enable_mtls")) is True


def test_access_control_references_are_consistent():
    section = acl.example_config("a")["access_control"]
    rule_ids = [r["id"] for r in section["rules"]]
    subject_ids = [s["id"] for s in section["subjects"]]
    assert len(set(rule_ids)) == len(rule_ids) and len(set(subject_ids)) == len(subject_ids)
    for policy in section["policies"]:
        assert set(policy["rules"]) <= set(rule_ids) and set(policy["subjects"]) <= set(subject_ids)
    assert all(s["cert_common_names"] for s in section["subjects"])  # Zenoh refuses an empty list
    assert all(r["permission"] == "allow" for r in section["rules"])  # default deny does the rest
    names = {n for s in section["subjects"] for n in s["cert_common_names"]}
    assert names == {"device:a:rig-1", "device:a:exo-1", "device:a:cable-1", "backend:a:backend-1",
                     "monitor:a:monitor-1", "router:b:router"}


def test_device_rules_name_only_the_devices_own_keys():
    for grant in acl.device_grants("a", "rig-1"):
        if grant.messages == ("declare_subscriber",) and grant.flow == acl.EGRESS:
            continue  # declarations of the backends' subscriptions, so its publishers send
        assert all(k.startswith("rehab/a/devices/rig-1/") for k in grant.key_exprs), grant


def test_monitor_rules_send_nothing_but_subscriptions():
    sent = {m for g in acl.monitor_grants() if g.flow == acl.INGRESS for m in g.messages}
    assert sent == {"declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"}


def test_router_config_meshes_only_when_asked():
    alone = acl.router_config(site="a", port=7447, tls_dir="/t", devices=["rig-1"])
    assert "connect" not in alone
    meshed = acl.router_config(site="b", port=7448, tls_dir="/t", peers=[("a", "router")], connect=["tls/10.0.0.1:7447"])
    assert meshed["connect"]["endpoints"] == ["tls/10.0.0.1:7447"]
    with pytest.raises(ValueError):
        acl.router_config(site="a", port=7447, tls_dir="/t", peers=[("a", "router")])
    with pytest.raises(ValueError):
        acl.access_control("a", devices=["rig-1", "rig-1"])


def test_load_config_refuses_a_config_that_is_not_a_routers(tmp_path):
    peer = tmp_path / "peer.json5"
    peer.write_text('{mode: "peer"}')
    with pytest.raises(ValueError, match="router"):
        load_config(peer)
    with pytest.raises(ValueError, match="KEY:VALUE"):
        load_config(router_file("a"), ["no-separator"])


def _lines(stream, out: queue.Queue) -> None:
    for line in stream:
        out.put(line)


def test_rehab_router_is_wired_into_the_console_script(tmp_path, capsys):
    peer = tmp_path / "peer.json5"
    peer.write_text('{mode: "peer"}')
    assert rehab(["router", "--config", str(peer)]) == 2
    assert "needs mode" in capsys.readouterr().err


def test_router_process_runs_the_committed_config_until_sigterm(tmp_path):
    pki = make_pki(tmp_path)
    port = free_port()
    # `rehab router`'s own module: the console script also imports every analysis
    # (scipy, control), a minute's start on a loaded 2-core machine.
    cmd = [sys.executable, "-m", "backend.deploy.router", "--config", str(router_file("a"))]
    for item in router_overrides("a", port=port, tls_dir=pki.tls_dir("a")):
        cmd += ["--cfg", item]
    log = tmp_path / "router.log"
    with open(log, "w") as stderr:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=stderr, text=True)
    try:
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_lines, args=(proc.stdout, lines), daemon=True).start()
        try:
            line = lines.get(timeout=60)
        except queue.Empty:
            pytest.fail(f"no 'up' line in 60 s; exit {proc.poll()}; stderr: {log.read_text()}")
        assert " up, listening on " in line and f"tls/127.0.0.1:{port}" in line, line
        with ExitStack() as stack:
            site = Site("a", port=port, pki=pki, stack=stack, open_router=False)
            rig, backend = site.client("rig-1"), site.client(BACKEND)
            states = Inbox(backend, "rehab/a/devices/*/state")
            state = rig.declare_publisher("rehab/a/devices/rig-1/state")
            assert keep_sending(lambda: state.put(b"s"), until=lambda: states.has(b"s"), timeout_s=POSITIVE_TIMEOUT_S)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
