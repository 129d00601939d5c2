"""Shared fixtures: free ports, a backend process, device nodes over loopback Zenoh.

Every test gets its own site name and ports, so tests never see each other's
devices, nor a `make run` on the same machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from types import SimpleNamespace

import httpx
import pytest

from backend.database.core import Database
from backend.deploy.ports import free_port as _free_port
from backend.user.schemas import UserCreate
from backend.user.service import create_user
from hardware.node.cli import DEFAULT_PERIODS_S
from hardware.node.plant import make_plant
from hardware.node.runtime import DeviceNode
from hardware.profiles import load_rig_profile
from hardware.zenoh_config import make_config

ROOT = Path(__file__).resolve().parent.parent


_GIVEN_PORTS: set[int] = set()


def free_port() -> int:
    """A free loopback port, never one already handed out in this run: the OS may
    give a just-closed port again, and two servers of one test would then clash."""
    return _free_port(_GIVEN_PORTS)


PASSWORD = "correct-horse-battery"
# How long a test backend may take to answer /api/health after its start [s].
START_TIMEOUT_S = 90.0
USERS = {"admin": "admin", "therapist": "therapist", "therapist2": "therapist", "viewer": "viewer"}


def therapist_and_patient_database(url: str) -> tuple[Database, SimpleNamespace]:
    """A migrated database at ``url`` with one therapist ("ana") and one patient: ``(database, ids)``.

    ``ids.user`` and ``ids.patient`` are their ids; the caller disposes of the database.
    """
    from datetime import date

    from backend.database.core import upgrade
    from backend.patient.models import Patient

    upgrade(url)
    database = Database(url)
    with database.session() as s:
        user = create_user(s, spec=UserCreate(username="ana", password=PASSWORD, role="therapist"))
        patient = Patient(name="P", birth_date=date(1970, 1, 1), sex="female", height_m=1.7, mass_kg=65.0,
                          anthropometrics={}, limits={})
        s.add(patient)
        s.commit()
        ids = SimpleNamespace(user=user.id, patient=patient.id)
    return database, ids


class Backend:
    """A backend node in its own process (so a test can kill it), with users and a patient.

    ``client`` is logged in as ``therapist``, who is assigned to ``patient_id``;
    ``login(name)`` gives a client for any of :data:`USERS`. With ``user_ids``
    (another backend's, on the same ``database_url``) the users are not created again.
    """

    def __init__(self, site: str, database_url: str = "", extra_env: dict | None = None, extra_listen: tuple[str, ...] = (),
                 user_ids: dict[str, int] | None = None):
        self.site = site
        self.data_dir = Path(tempfile.mkdtemp(prefix="rehab-test-"))
        self.http_port = free_port()
        self.zenoh_port = free_port()
        self.zenoh_endpoint = f"tcp/127.0.0.1:{self.zenoh_port}"
        self.url = f"http://127.0.0.1:{self.http_port}"
        listen = ",".join((self.zenoh_endpoint, *extra_listen))  # extra: e.g. a udp/ endpoint for a lossy relay
        env = dict(os.environ, REHAB_SITE=site, REHAB_ZENOH_LISTEN=listen, REHAB_DATA_DIR=str(self.data_dir))
        if database_url:
            env["REHAB_DATABASE_URL"] = database_url
        env.update(extra_env or {})
        self.database_url = database_url or f"sqlite:///{self.data_dir / 'rehab.db'}"
        self.log_path = self.data_dir / "backend.log"
        self._log = open(self.log_path, "wb")
        self._env = env
        self._launch()
        # A second backend on a shared database finds the users there (user_ids of the first).
        self.user_ids = user_ids if user_ids is not None else self._create_users()
        self._clients: list[httpx.Client] = []
        self.client = self.login("therapist")
        r = self.client.post(
            "/api/patients",
            json={"name": "Test Patient", "birth_date": "1970-05-01", "sex": "female", "height_m": 1.70, "mass_kg": 65.0},
        )
        assert r.status_code == 201, r.text
        self.patient_id = r.json()["id"]

    def _launch(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "serve", "--port", str(self.http_port)],
            cwd=ROOT,
            env=self._env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )
        anonymous = httpx.Client(base_url=self.url, timeout=10.0)
        # A positive wait, so generous: on a busy 2-core VM (two CPU hogs, another suite)
        # a start with its migrations, router and warm workers has taken over 30 s.
        deadline = time.monotonic() + START_TIMEOUT_S
        try:
            while True:
                try:
                    if anonymous.get("/api/health").status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                if self.process.poll() is not None:
                    raise RuntimeError("backend exited during start-up")
                if time.monotonic() > deadline:
                    raise RuntimeError(f"backend did not answer /api/health within {START_TIMEOUT_S:.0f} s")
                time.sleep(0.1)
        except RuntimeError:
            self.kill()  # not left running for the rest of the suite
            raise
        finally:
            anonymous.close()

    def restart(self) -> None:
        """Kill the backend (its embedded Zenoh router with it) and start it again on the
        same ports and data; ``client`` is logged in anew."""
        self.kill()
        self._launch()
        self.client = self.login("therapist")

    def _create_users(self) -> dict[str, int]:
        db = Database(self.database_url)
        ids = {}
        try:
            with db.session() as session:
                for name, role in USERS.items():
                    user = create_user(session, spec=UserCreate(username=name, password=PASSWORD, role=role))
                    session.flush()
                    ids[name] = user.id
                session.commit()
        finally:
            db.dispose()
        return ids

    def login(self, name: str) -> httpx.Client:
        client = httpx.Client(base_url=self.url, timeout=30.0)
        r = client.post("/api/auth/login", json={"username": name, "password": PASSWORD})
        assert r.status_code == 200, r.text
        self._clients.append(client)
        return client

    def anonymous(self) -> httpx.Client:
        client = httpx.Client(base_url=self.url, timeout=30.0)
        self._clients.append(client)
        return client

    def wait_device(self, device_id: str, timeout_s: float = 10.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for d in self.client.get("/api/devices").json():
                if d["id"] == device_id and d["online"] and d["kind"]:
                    return d
            time.sleep(0.05)
        raise AssertionError(f"device {device_id} not online within {timeout_s} s")

    def kill(self) -> None:
        self.process.kill()
        self.process.wait(timeout=10)

    def log_text(self) -> str:
        """Everything the backend process printed so far."""
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def close(self) -> None:
        for client in self._clients:
            client.close()
        self._log.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()


@pytest.fixture
def site() -> str:
    return f"t{uuid.uuid4().hex[:10]}"


@pytest.fixture
def backend(site):
    b = Backend(site)
    yield b
    b.close()


@pytest.fixture
def unguarded_backend(site):
    """A backend whose simulated rigs accept gains outside the stable region."""
    b = Backend(site, extra_env={"REHAB_ALLOW_UNSTABLE_GAINS_ON_SIMULATORS": "1"})
    yield b
    b.close()


@pytest.fixture
def start_device(request):
    """Start in-process device nodes attached to the test's backend's router."""
    backend = request.getfixturevalue("unguarded_backend" if "unguarded_backend" in request.fixturenames else "backend")
    nodes: list[DeviceNode] = []

    def start(
        device_id: str = "rig-1", *, kind: str = "pneumatic", period_s: float | None = None, patient: str = "none", seed: int = 0
    ) -> DeviceNode:
        period_s = period_s or DEFAULT_PERIODS_S[kind]
        plant = make_plant(kind, period_s=period_s, profile=load_rig_profile("seed-002"), patient=patient, seed=seed)
        node = DeviceNode(
            plant,
            device_id=device_id,
            site=backend.site,
            zenoh_config=make_config(mode="peer", connect=[backend.zenoh_endpoint]),
        )
        node.start()
        nodes.append(node)
        backend.wait_device(device_id)
        return node

    yield start
    for node in nodes:
        node.stop()


@pytest.fixture
def device_process(request):
    """Start device nodes as processes of their own (``rehab device``), attached to
    the test's backend's router.

    For the browser tests: a node in the test's process shares the GIL with
    Playwright's client, whose event dispatch while a page loads held the node's
    loop thread past its watchdog (3 periods) in most runs on a busy machine.
    """
    backend = request.getfixturevalue("unguarded_backend" if "unguarded_backend" in request.fixturenames else "backend")
    procs: list[subprocess.Popen] = []

    def start(device_id: str = "rig-1", *, kind: str = "pneumatic", patient: str = "none", connect: str | None = None,
              extra_args: tuple[str, ...] = ()) -> subprocess.Popen:
        log = open(backend.data_dir / f"device-{device_id}.log", "wb")  # read it when a session faults
        proc = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "device", "--kind", kind, "--id", device_id, "--site", backend.site,
             "--connect", connect or backend.zenoh_endpoint, "--patient", patient, *extra_args],
            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
        )
        log.close()  # the child has its own copy
        procs.append(proc)
        backend.wait_device(device_id, timeout_s=30.0)
        return proc

    yield start
    for proc in procs:
        proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture(scope="session")
def postgres_server():
    from tests.pg import PostgresServer

    server = PostgresServer(free_port())
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path):
    """An empty database of each kind: the same tests run on SQLite and PostgreSQL."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'rehab.db'}"
    return request.getfixturevalue("postgres_server").create_database()
