"""``rehab deploy demo --dir D``: two sites of the router mesh on loopback, until it is killed.

What it brings up, everything under ``D`` (which must be new or empty):

* a CA (``D/ca``) and, per site, every node's certificate (``D/certs/<site>/``,
  with the CA's certificate beside them, as each machine would hold it);
* per site ``a`` and ``b`` a Zenoh router with mutual TLS and access control
  (:mod:`backend.deploy.acl`, config ``D/router-<site>.json5``, run as
  ``rehab router``); site b's dials site a's, so the two are meshed;
* one PostgreSQL server (``D/pg``, :class:`backend.deploy.postgres.PostgresServer`)
  with one database, ``rehab``, that both backends share;
* per site a backend (``rehab serve``: ``REHAB_SITE``, ``REHAB_DATABASE_URL``,
  ``REHAB_ZENOH_MODE=client`` over TLS to its site's router with the
  ``backend-1`` certificate, ``REHAB_DATA_DIR=D/sites/<site>``) and the three
  simulated devices of ``rehab run`` (``rig-1``, ``exo-1``, ``cable-1``), each
  with its device certificate;
* the user ``admin``, whose generated password is in ``D/admin-password``
  (mode 0600), for both backends.

Once every backend lists its three devices online it prints one JSON line on
standard output (progress goes to standard error)::

    {"ca": "D/ca/ca.crt", "certs_dir": "D/certs",
     "sites": {"a": {"router": "tls/127.0.0.1:P", "backend": "http://127.0.0.1:P"}, "b": {...}},
     "admin_password_file": "D/admin-password"}

and writes the same to ``D/demo.json``.  ``D/pids.json`` has the process id of
each process it started (and the process groups of the backends, whose session
workers and recorders are in them); ``D/logs/`` their output.  SIGTERM or SIGINT
stops everything, devices first, then backends, routers and PostgreSQL; the
command is also the *subreaper* of what it started, so a backend's children that
outlive their backend are collected too.  A child that dies meanwhile (a killed
router) is reported on standard error and the rest keeps running.  Killed itself
with SIGKILL, its children still get SIGTERM (``PR_SET_PDEATHSIG``), but the
PostgreSQL server stays: ``pg_ctl -D D/pg/data stop``.
"""

from __future__ import annotations

import argparse
import ctypes
import http.cookiejar
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

from backend.cli import SIMULATED_DEVICES
from backend.deploy import acl, certs
from backend.deploy.postgres import PostgresServer
from backend.deploy.ports import free_port
from hardware.node import cli as device_cli

__all__ = ["Demo", "DemoError", "add_arguments", "main", "run"]

SITES = ("a", "b")
BACKEND, MONITOR, ROUTER = "backend-1", "monitor-1", "router"
# A busy 2-core machine takes several seconds per Python process to start (numpy,
# scipy, zenoh): generous bounds for what must come up, short ones for stopping.
START_TIMEOUT_S = 180.0
STOP_TIMEOUTS_S = {"device": 10.0, "backend": 30.0, "router": 10.0}

_PR_SET_PDEATHSIG, _PR_SET_CHILD_SUBREAPER = 1, 36


class DemoError(RuntimeError):
    """Something the demo needs did not come up."""


class _Stopped(Exception):
    """SIGTERM or SIGINT arrived."""


def _prctl(option: int, value: int) -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(option, value, 0, 0, 0)
    except OSError:  # not Linux: no subreaper, no death signal
        pass


def _die_with_parent() -> None:
    # In the child: SIGTERM when the demo dies, even by SIGKILL.
    _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _log(message: str) -> None:
    print(f"rehab deploy demo: {message}", file=sys.stderr, flush=True)


@dataclass
class _Child:
    name: str  # e.g. "a/router", "b/rig-1"
    tier: str  # "device", "backend" or "router": the order of stopping
    process: subprocess.Popen
    log: Path
    reported: bool = False


@dataclass
class _Site:
    name: str
    router_port: int
    http_port: int
    viser_port: int
    tls_dir: Path
    children: list[_Child] = field(default_factory=list)

    @property
    def router(self) -> str:
        return f"tls/127.0.0.1:{self.router_port}"

    @property
    def backend(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"


class Demo:
    """The two-site mesh of this module's docstring, in ``directory``.

    Parameters
    ----------
    directory : path
        New or empty.
    python : str
        The interpreter that runs the routers, backends and devices.
    """

    def __init__(self, directory: str | os.PathLike, *, python: str = sys.executable):
        self.dir = Path(directory).absolute()
        self.python = python
        self.children: list[_Child] = []
        self.postgres: PostgresServer | None = None
        self._ports: set[int] = set()
        self.sites = {
            s: _Site(s, self._port(), self._port(), self._port(), self.dir / "certs" / s) for s in SITES
        }

    def _port(self) -> int:
        return free_port(self._ports)

    # -- start ------------------------------------------------------------------------
    def start(self) -> dict:
        """Bring everything up; return the JSON-ready summary once it all answers.

        Raises
        ------
        DemoError
            If ``directory`` is not empty, or a part did not come up in time.
        """
        if self.dir.exists() and any(self.dir.iterdir()):
            raise DemoError(f"{self.dir} is not empty: give a new directory (rm -r it to start over)")
        self.dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        (self.dir / "logs").mkdir()
        started = time.monotonic()
        self._certificates()
        # Each step starts what it can at once and waits only for what the next needs.
        routers = [self._router(site) for site in self.sites.values()]
        url = self._database()  # meanwhile the routers come up
        password = self._admin(url)
        for site, router in zip(self.sites.values(), routers):
            self._wait(lambda: "zenoh router" in router.log.read_text(errors="replace"), router, "its 'up' line")
            _log(f"site {site.name}: router {site.router}")  # real-time once up (backend.deploy.router)
        backends = [self._backend(site, url) for site in self.sites.values()]
        # Devices need only their router: they come online once their backend is up.
        # Spread over the CPUs as `rehab run` does (a session's worker joins its device's),
        # each ticking apart from the others on its CPU.
        devices = [(site, kind, device_id) for site in self.sites.values() for kind, device_id in SIMULATED_DEVICES]
        placements = device_cli.placement_args([(kind, f"{site.name}/{device_id}") for site, kind, device_id in devices])
        for (site, kind, device_id), placement in zip(devices, placements):
            self._device(site, kind, device_id, placement)
        for site, backend in zip(self.sites.values(), backends):
            self._wait(lambda: _get(site.backend + "/api/health") == 200, backend, "/api/health")
            _log(f"site {site.name}: backend {site.backend}")
        for site in self.sites.values():
            self._wait_devices(site, password)
        _log(f"up in {time.monotonic() - started:.0f} s")
        summary = {
            "ca": str(self.dir / "ca" / certs.CA_CERT_FILE),
            "certs_dir": str(self.dir / "certs"),
            "sites": {s.name: {"router": s.router, "backend": s.backend} for s in self.sites.values()},
            "admin_password_file": str(self.dir / "admin-password"),
        }
        (self.dir / "demo.json").write_text(json.dumps(summary, indent=2) + "\n")
        return summary

    def _certificates(self) -> None:
        ca_dir = self.dir / "ca"
        certs.init_ca(ca_dir)
        for site in self.sites.values():
            nodes = [("router", ROUTER), ("backend", BACKEND), ("monitor", MONITOR)]
            nodes += [("device", device_id) for _, device_id in SIMULATED_DEVICES]
            for role, name in nodes:
                certs.issue(ca_dir, role=role, name=name, site=site.name, out=site.tls_dir)
            shutil.copy(ca_dir / certs.CA_CERT_FILE, site.tls_dir / certs.CA_CERT_FILE)
        _log(f"CA and certificates in {self.dir / 'certs'}")

    def _database(self) -> str:
        if os.geteuid() == 0:
            # The server runs as the postgres user, who must reach D/pg; every secret
            # in D is a 0600 file and the CA's directory is 0700, so D may be 0711.
            self.dir.chmod(0o711)
        port = self._port()
        try:
            self.postgres = PostgresServer(port, self.dir / "pg")
        except (RuntimeError, subprocess.SubprocessError, OSError) as exc:
            raise DemoError(f"PostgreSQL did not start in {self.dir / 'pg'}: {exc}") from exc
        self._write_pids()
        url = self.postgres.create_database("rehab")
        _log(f"PostgreSQL on 127.0.0.1:{port}, database rehab")
        return url

    def _admin(self, url: str) -> str:
        # Migrated here, once, before the backends: two backends migrating one new
        # database at the same time would race on Alembic's table.
        from backend.database.core import Database, upgrade
        from backend.user.schemas import UserCreate
        from backend.user.service import create_user

        upgrade(url)
        password = secrets.token_urlsafe(12)
        db = Database(url)
        try:
            with db.session() as session:
                create_user(session, spec=UserCreate(username="admin", password=password, role="admin", display_name="Administrator"))
                session.commit()
        finally:
            db.dispose()
        path = self.dir / "admin-password"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(password + "\n")
        _log(f"user admin, password in {path}")
        return password

    def _spawn(self, site: _Site, name: str, tier: str, cmd: list[str], env: dict | None = None) -> _Child:
        log = self.dir / "logs" / f"{site.name}-{name}.log"
        with open(log, "wb") as fh:
            # Its own session: a Ctrl-C at the terminal reaches the demo only, which
            # then stops the children in order; the group holds a backend's children.
            process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                       start_new_session=True, preexec_fn=_die_with_parent)
        child = _Child(f"{site.name}/{name}", tier, process, log)
        self.children.append(child)
        site.children.append(child)
        self._write_pids()
        return child

    def _router(self, site: _Site) -> _Child:
        (other,) = (s for s in SITES if s != site.name)
        config = acl.router_config(
            site=site.name, port=site.router_port, tls_dir=str(site.tls_dir), router_name=ROUTER,
            devices=[d for _, d in SIMULATED_DEVICES], backends=[BACKEND], monitors=[MONITOR],
            peers=[(other, ROUTER)],
            # One link per pair of routers: the later site dials the earlier.
            connect=[self.sites[other].router] if site.name > other else [],
        )
        path = self.dir / f"router-{site.name}.json5"
        path.write_text(acl.render(config, header=f"Site {site.name}'s router of `rehab deploy demo`."))
        return self._spawn(site, "router", "router", [self.python, "-m", "backend.deploy.router", "--config", str(path)])

    def _backend(self, site: _Site, url: str) -> _Child:
        env = {k: v for k, v in os.environ.items() if not k.startswith("REHAB_")}  # nothing of the caller's set-up
        env.update(
            REHAB_SITE=site.name,
            REHAB_DATABASE_URL=url,
            REHAB_ZENOH_MODE="client",
            REHAB_ZENOH_CONNECT=site.router,
            REHAB_ZENOH_TLS_CA=str(site.tls_dir / certs.CA_CERT_FILE),
            REHAB_ZENOH_TLS_CERT=str(site.tls_dir / f"{BACKEND}.crt"),
            REHAB_ZENOH_TLS_KEY=str(site.tls_dir / f"{BACKEND}.key"),
            REHAB_DATA_DIR=str(self.dir / "sites" / site.name),
            REHAB_VISER_PORT=str(site.viser_port),  # two backends on one machine: two 3-D views
        )
        return self._spawn(site, "backend", "backend", [self.python, "-m", "backend.cli", "serve", "--host", "127.0.0.1",
                                                        "--port", str(site.http_port)], env=env)

    def _device(self, site: _Site, kind: str, device_id: str, placement: list[str]) -> None:
        tls = site.tls_dir
        self._spawn(site, device_id, "device", [
            self.python, "-m", "hardware.node", "--kind", kind, "--id", device_id, "--site", site.name,
            "--zenoh-mode", "client", "--connect", site.router, "--tls-ca", str(tls / certs.CA_CERT_FILE),
            "--tls-cert", str(tls / f"{device_id}.crt"), "--tls-key", str(tls / f"{device_id}.key"),
            *placement,
        ])

    def _wait_devices(self, site: _Site, password: str) -> None:
        backend = next(c for c in site.children if c.tier == "backend")
        opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(http.cookiejar.CookieJar()))
        login = urllib.request.Request(site.backend + "/api/auth/login", method="POST",
                                       data=json.dumps({"username": "admin", "password": password}).encode(),
                                       headers={"Content-Type": "application/json"})
        try:
            with opener.open(login, timeout=30) as r:
                r.read()
        except (urllib.error.URLError, OSError) as exc:
            raise DemoError(f"site {site.name}: admin cannot sign in at {site.backend}: {exc}") from exc
        wanted = {d for _, d in SIMULATED_DEVICES}

        def online() -> bool:
            try:
                with opener.open(site.backend + "/api/devices", timeout=30) as r:
                    devices = json.loads(r.read())
            except (urllib.error.URLError, OSError):
                return False
            return wanted <= {d["id"] for d in devices if d["online"] and d["kind"]}

        self._wait(online, backend, f"its devices {sorted(wanted)} online")
        _log(f"site {site.name}: devices {', '.join(sorted(wanted))} online")

    def _wait(self, ready, child: _Child, what: str) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not ready():
            if child.process.poll() is not None:
                raise DemoError(f"{child.name} exited ({child.process.returncode}) before {what}; "
                                f"its log {child.log}:\n{_tail(child.log)}")
            if time.monotonic() > deadline:
                raise DemoError(f"{child.name}: no {what} within {START_TIMEOUT_S:.0f} s; its log {child.log}:\n{_tail(child.log)}")
            time.sleep(0.2)

    def _write_pids(self) -> None:
        pids: dict = {"demo": os.getpid(), "postgres": self.postgres.pid if self.postgres else None, "sites": {}}
        for site in self.sites.values():
            pids["sites"][site.name] = {c.name.split("/", 1)[1]: c.process.pid for c in site.children}
        # A child started in a session of its own leads its process group.
        pids["process_groups"] = [c.process.pid for c in self.children]
        tmp = self.dir / "pids.json.tmp"
        tmp.write_text(json.dumps(pids, indent=2) + "\n")
        tmp.replace(self.dir / "pids.json")  # readers never see half a file

    # -- run --------------------------------------------------------------------------
    def watch(self) -> None:
        """Report children that exit, until a signal raises :class:`_Stopped`."""
        while True:
            for child in self.children:
                if not child.reported and child.process.poll() is not None:
                    child.reported = True
                    _log(f"{child.name} exited ({child.process.returncode}); the rest keeps running")
            self._reap()
            time.sleep(0.5)

    def _reap(self) -> None:
        """Collect every exited descendant: our own children through Popen, orphans here.

        As the subreaper, descendants whose parent died (a backend's workers, the
        PostgreSQL server) are children of this process.
        """
        started = {c.process.pid: c for c in self.children}
        while True:
            try:
                # WNOWAIT: look first, so that Popen reaps its own child and keeps its exit code.
                info = os.waitid(os.P_ALL, 0, os.WEXITED | os.WNOHANG | os.WNOWAIT)
            except ChildProcessError:
                return
            if info is None:
                return
            child = started.get(info.si_pid)
            if child is not None and child.process.returncode is None:
                child.process.poll()
            else:
                try:
                    os.waitpid(info.si_pid, 0)
                except ChildProcessError:
                    pass

    # -- stop -------------------------------------------------------------------------
    def stop(self) -> None:
        """Stop everything started, devices first, then backends, routers, PostgreSQL."""
        for tier in ("device", "backend", "router"):
            children = [c for c in self.children if c.tier == tier]
            for c in children:
                if c.process.poll() is None:
                    c.process.terminate()
            deadline = time.monotonic() + STOP_TIMEOUTS_S[tier]
            for c in children:
                try:
                    c.process.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    _log(f"{c.name} did not stop within {STOP_TIMEOUTS_S[tier]:.0f} s: killed")
                    c.process.kill()
                    c.process.wait()
            for c in children:
                # What the child left in its group (a backend's fork server, workers, recorders).
                self._end_group(c.process.pid)
        self._stop_postgres()
        deadline = time.monotonic() + 10.0
        while True:  # the last orphans' exits
            self._reap()
            try:
                os.waitid(os.P_ALL, 0, os.WEXITED | os.WNOHANG | os.WNOWAIT)
            except ChildProcessError:
                return
            if time.monotonic() > deadline:
                _log("some descendants did not exit")
                return
            time.sleep(0.05)

    def _stop_postgres(self) -> None:
        # pg_ctl's postmaster.pid names the server even if a signal came before
        # PostgresServer returned.
        try:
            pid = int((self.dir / "pg" / "data" / "postmaster.pid").read_text().split("\n", 1)[0])
        except (OSError, ValueError):
            return
        if self.postgres is not None:
            try:
                self.postgres.stop("fast")
                return
            except (RuntimeError, subprocess.SubprocessError, OSError) as exc:
                _log(f"pg_ctl stop failed ({exc}): ending PostgreSQL by signal")
        try:
            os.kill(pid, signal.SIGINT)  # the postmaster's "fast" shutdown
        except ProcessLookupError:
            return
        self._end_group(pid, grace_s=20.0)  # pg_ctl made it a session leader

    def _end_group(self, pgid: int, grace_s: float = 5.0) -> None:
        """SIGTERM the process group ``pgid``, SIGKILL what is left of it after ``grace_s``."""
        try:
            os.killpg(pgid, signal.SIGTERM)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline:
            self._reap()
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)
        _log(f"process group {pgid} did not end within {grace_s:.0f} s: killed")
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _get(url: str) -> int | None:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status
    except (urllib.error.URLError, OSError):
        return None


def _tail(path: Path, lines: int = 20) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _raise_stopped(signum, frame) -> None:
    # Once: the stop itself must not be interrupted by a second signal.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise _Stopped(signum)


# -- CLI ------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``demo`` to the ``rehab deploy`` parser."""
    sub = parser.add_subparsers(dest="deploy_command", required=True)
    demo = sub.add_parser("demo", help="two meshed sites on loopback (routers with mTLS and ACL, PostgreSQL, "
                                       "backends, simulated devices) until killed")
    demo.add_argument("--dir", required=True, type=Path, help="new or empty directory for everything it makes")


def run(args: argparse.Namespace) -> int:
    """Run ``rehab deploy demo`` until SIGTERM or SIGINT: 0 then, 1 if it did not come up."""
    # Orphaned descendants (a backend's children, the PostgreSQL server that
    # pg_ctl leaves) become ours, so nothing outlives the demo unnoticed.
    _prctl(_PR_SET_CHILD_SUBREAPER, 1)
    signal.signal(signal.SIGTERM, _raise_stopped)
    signal.signal(signal.SIGINT, _raise_stopped)
    demo = Demo(args.dir)
    code = 0
    try:
        summary = demo.start()
        print(json.dumps(summary), flush=True)
        demo.watch()
    except _Stopped:
        _log("stopping")
    except DemoError as exc:
        _log(str(exc))
        code = 1
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        demo.stop()
        _log("stopped")
    return code


def main(argv: list[str] | None = None) -> int:
    """``python -m backend.deploy.demo``: the same as ``rehab deploy``."""
    parser = argparse.ArgumentParser(prog="rehab deploy", description=__doc__.split("\n", 1)[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
