"""Nodes presenting their certificate to their site's router (deploy/README.md, "Nodes over mutual TLS").

The config tests open no network; the last test runs a router from a config of
``backend.deploy.acl``, a backend and a device node over real TLS on loopback.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from backend.config import Settings
from backend.deploy import acl, certs
from hardware.node import cli as device_cli
from hardware.zenoh_config import TlsFiles, make_config, tls_from_env
from tests.conftest import ROOT, Backend, free_port

ROUTER = "tls/127.0.0.1:7447"


def _get(config, key: str):
    return json.loads(config.get_json(key))


@pytest.fixture
def files(tmp_path) -> TlsFiles:
    # Only their names matter until a session opens.
    for name in ("ca.crt", "rig-1.crt", "rig-1.key"):
        (tmp_path / name).write_text("PEM\n")
    return TlsFiles(str(tmp_path / "ca.crt"), str(tmp_path / "rig-1.crt"), str(tmp_path / "rig-1.key"))


@pytest.fixture
def no_tls_env(monkeypatch):
    for name in ("REHAB_ZENOH_TLS_CA", "REHAB_ZENOH_TLS_CERT", "REHAB_ZENOH_TLS_KEY"):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def _set_tls_env(monkeypatch, files: TlsFiles) -> None:
    monkeypatch.setenv("REHAB_ZENOH_TLS_CA", files.ca)
    monkeypatch.setenv("REHAB_ZENOH_TLS_CERT", files.certificate)
    monkeypatch.setenv("REHAB_ZENOH_TLS_KEY", files.private_key)


def test_tls_files_make_a_client_presenting_its_certificate(files, no_tls_env):
    config = make_config(mode="client", connect=[ROUTER], tls=files)
    assert _get(config, "mode") == "client"
    assert _get(config, "connect/endpoints") == [ROUTER]
    assert _get(config, "scouting/multicast/enabled") is False
    assert _get(config, "connect/exit_on_failure") is False  # a device may start before its router
    tls = _get(config, "transport/link/tls")
    assert tls["root_ca_certificate"] == files.ca
    assert tls["connect_certificate"] == files.certificate and tls["connect_private_key"] == files.private_key
    assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
    # The very section of the mesh's client side the ACL tests use.
    expected = acl.client_config(connect=[ROUTER], ca_certificate=files.ca, certificate=files.certificate,
                                 private_key=files.private_key)["transport"]["link"]["tls"]
    assert {k: tls[k] for k in expected} == expected


def test_a_peer_over_tls_is_a_client_of_its_router(files, no_tls_env):
    # The session worker asks for a peer; over TLS it must not link past the router's ACL.
    config = make_config(mode="peer", connect=[ROUTER], tls=files)
    assert _get(config, "mode") == "client"
    listen = _get(config, "listen/endpoints")
    # Zenoh's default (one list per mode) or none: a client listens on nothing.
    assert (listen.get("client") if isinstance(listen, dict) else listen) in ([], None), listen


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mode": "router", "listen": ["tls/127.0.0.1:7447"]}, "rehab router --config"),
        ({"mode": "client", "listen": ["tls/127.0.0.1:7448"], "connect": [ROUTER]}, "listens on nothing"),
        ({"mode": "client"}, "tls/HOST:PORT"),
        ({"mode": "client", "connect": ["tcp/127.0.0.1:7447"]}, "tls/HOST:PORT"),
    ],
)
def test_tls_refuses_what_would_bypass_or_miss_the_router(files, no_tls_env, kwargs, message):
    with pytest.raises(ValueError, match=message.replace("/", ".")):
        make_config(**kwargs, tls=files)


def test_a_missing_tls_file_is_named(files, no_tls_env):
    os.unlink(files.private_key)
    with pytest.raises(FileNotFoundError, match="rig-1.key"):
        make_config(mode="client", connect=[ROUTER], tls=files)


def test_without_tls_the_config_is_as_before(no_tls_env):
    config = make_config(mode="peer", connect=["tcp/127.0.0.1:7447"])
    assert _get(config, "mode") == "peer" and _get(config, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(config, "transport/link/tls/root_ca_certificate") is None
    assert _get(config, "transport/link/tls/connect_certificate") is None


def test_the_environment_gives_every_process_of_a_node_its_tls_files(files, no_tls_env, tmp_path):
    # What a backend's session workers, recorders and 3-D viewer get: its environment.
    _set_tls_env(no_tls_env, files)
    worker = make_config(mode="peer", connect=[ROUTER])  # as backend/session/worker.py asks
    recorder = make_config(mode="client", connect=[ROUTER])  # as backend/recording/process.py asks
    for config in (worker, recorder):
        assert _get(config, "mode") == "client"
        assert _get(config, "transport/link/tls/connect_certificate") == files.certificate
    # Explicitly none: a test's own router next to a TLS environment.
    assert _get(make_config(mode="peer", connect=[ROUTER], tls=None), "mode") == "peer"
    # Relative names are the node's working directory's, also for a child started elsewhere.
    no_tls_env.chdir(tmp_path)
    no_tls_env.setenv("REHAB_ZENOH_TLS_CA", "ca.crt")
    assert tls_from_env().ca == str(tmp_path / "ca.crt")


@pytest.mark.parametrize(
    "env, message",
    [
        ({"REHAB_ZENOH_TLS_CERT": "a.crt", "REHAB_ZENOH_TLS_KEY": "a.key"}, "need REHAB_ZENOH_TLS_CA"),
        ({"REHAB_ZENOH_TLS_CA": "ca.crt", "REHAB_ZENOH_TLS_CERT": "a.crt"}, "go together"),
    ],
)
def test_incomplete_tls_environment_is_refused(env, message):
    with pytest.raises(ValueError, match=message):
        tls_from_env(env)


@pytest.mark.parametrize("mode", ["peer", "router", None])
def test_backend_refuses_tls_unless_it_is_a_client(files, no_tls_env, mode):
    _set_tls_env(no_tls_env, files)
    no_tls_env.setenv("REHAB_ZENOH_CONNECT", ROUTER)
    if mode is None:
        no_tls_env.delenv("REHAB_ZENOH_MODE", raising=False)  # the default: its own router
    else:
        no_tls_env.setenv("REHAB_ZENOH_MODE", mode)
    with pytest.raises(ValueError, match="must be a Zenoh client of its site's router"):
        Settings.from_env()


def test_backend_over_tls_as_a_client(files, no_tls_env):
    _set_tls_env(no_tls_env, files)
    no_tls_env.setenv("REHAB_ZENOH_MODE", "client")
    no_tls_env.setenv("REHAB_ZENOH_CONNECT", ROUTER)
    settings = Settings.from_env()
    assert settings.zenoh_tls == files and settings.worker_endpoints() == [ROUTER]
    no_tls_env.setenv("REHAB_ZENOH_CONNECT", "tcp/127.0.0.1:7447")
    with pytest.raises(ValueError, match="tls/HOST:PORT"):
        Settings.from_env()


def _device_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    device_cli.add_arguments(parser)
    return parser.parse_args(["--kind", "pneumatic", "--id", "rig-1", "--site", "a", "--connect", ROUTER, *argv])


def test_device_arguments(files, no_tls_env):
    tls = ("--tls-ca", files.ca, "--tls-cert", files.certificate, "--tls-key", files.private_key)
    config = device_cli.zenoh_config(_device_args(*tls))
    assert _get(config, "mode") == "client"  # the default over TLS
    assert _get(config, "transport/link/tls/connect_certificate") == files.certificate
    with pytest.raises(SystemExit, match="past the router's access control"):
        device_cli.zenoh_config(_device_args(*tls, "--zenoh-mode", "peer"))
    with pytest.raises(SystemExit, match="need --tls-ca"):
        device_cli.zenoh_config(_device_args("--tls-cert", files.certificate, "--tls-key", files.private_key))
    with pytest.raises(SystemExit, match="private key"):
        device_cli.zenoh_config(_device_args("--tls-ca", files.ca, "--tls-cert", files.certificate))
    assert _get(device_cli.zenoh_config(_device_args()), "mode") == "peer"  # without TLS, as before
    # No shared-memory transport either way (hardware.zenoh_config: its lazy 16 MiB pool
    # was filled by a real-time thread during session starts).
    for node in (config, device_cli.zenoh_config(_device_args())):
        assert _get(node, "transport/shared_memory/enabled") is False


# -- over the network ----------------------------------------------------------------------
def _wait_for(predicate, process: subprocess.Popen, what: str, log: Path, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert process.poll() is None, f"{what}: exited ({process.returncode}):\n{log.read_text(errors='replace')}"
        assert time.monotonic() < deadline, f"{what}: not within {timeout_s} s:\n{log.read_text(errors='replace')}"
        time.sleep(0.1)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def test_device_comes_online_at_a_backend_through_a_router_with_access_control(tmp_path):
    """deploy/README.md's steps on loopback: certificates, the router's config, the router, a backend, a device."""
    ca_dir, tls = tmp_path / "ca", tmp_path / "tls"
    certs.init_ca(ca_dir)
    for role, name in (("router", "router"), ("backend", "backend-1"), ("device", "rig-1")):
        certs.issue(ca_dir, role=role, name=name, site="a", out=tls)
    shutil.copy(ca_dir / "ca.crt", tls / "ca.crt")
    port = free_port()
    router_config = tmp_path / "site-a-router.json5"
    rendered = subprocess.run(
        [sys.executable, "-m", "backend.deploy.acl", "--site", "a", "--port", str(port), "--tls-dir", str(tls),
         "--device", "rig-1", "--backend", "backend-1"],
        cwd=ROOT, check=True, capture_output=True, text=True, timeout=60,
    )
    router_config.write_text(rendered.stdout)
    router_log = tmp_path / "router.log"
    with open(router_log, "wb") as log:
        router = subprocess.Popen([sys.executable, "-m", "backend.deploy.router", "--config", str(router_config)],
                                  cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    backend = device = None
    endpoint = f"tls/127.0.0.1:{port}"
    try:
        _wait_for(lambda: "zenoh router" in router_log.read_text(errors="replace"), router, "router", router_log)
        backend = Backend("a", extra_env={
            "REHAB_ZENOH_MODE": "client", "REHAB_ZENOH_CONNECT": endpoint,
            "REHAB_ZENOH_TLS_CA": str(tls / "ca.crt"), "REHAB_ZENOH_TLS_CERT": str(tls / "backend-1.crt"),
            "REHAB_ZENOH_TLS_KEY": str(tls / "backend-1.key"),
        })
        device_log = tmp_path / "device.log"
        with open(device_log, "wb") as log:
            device = subprocess.Popen(
                [sys.executable, "-m", "hardware.node", "--kind", "pneumatic", "--id", "rig-1", "--site", "a",
                 "--zenoh-mode", "client", "--connect", endpoint, "--tls-ca", str(tls / "ca.crt"),
                 "--tls-cert", str(tls / "rig-1.crt"), "--tls-key", str(tls / "rig-1.key"), "--cpu", "none"],
                cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
            )
        d = backend.wait_device("rig-1", timeout_s=60.0)
        assert d["kind"] == "pneumatic" and d["site"] == "a"
        assert device.poll() is None and router.poll() is None
    finally:
        if device is not None:
            _stop(device)
        if backend is not None:
            backend.close()
        _stop(router)
