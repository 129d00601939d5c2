"""The ``rehab`` console script.

``rehab run``     the whole system on one machine: backend + simulated devices
``rehab serve``   the backend only
``rehab device``  one device node (simulated)
``rehab router``  a Zenoh router from a zenohd config; ``rehab certs`` its certificates
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time

import importlib

from hardware.node import cli as device_cli

__all__ = ["main"]

# The devices `rehab run` simulates: one of each kind.
SIMULATED_DEVICES = (("pneumatic", "rig-1"), ("knee_exo", "exo-1"), ("cable", "cable-1"))


# Analysis commands: (name, module, help). Each module has ``add_arguments(parser)``
# and ``run(args) -> int``, and also runs alone as ``python -m <module>``.
DOMAIN_COMMANDS = (
    ("stability", "backend.stability.cli", "stability regions of admittance gains (seed 002)"),
    ("assist", "backend.assist.cli", "design fuzzy output-feedback assistance for the knee exoskeleton (seed 000)"),
    ("identify", "backend.identification.cli", "identify a patient's leg impedance (seed 003)"),
    ("resist", "backend.resist.cli", "simulate active-resistive training on the cable robot (seed 001)"),
    ("calibration", "backend.calibration.cli", "fit the cable robot's innate joint torques from a calibration (seed 001)"),
)
# Beyond one machine (deploy/README.md), with the same add_arguments/run shape.
DEPLOY_COMMANDS = (
    ("certs", "backend.deploy.certs", "make the CA and the nodes' certificates for the router mesh"),
    ("router", "backend.deploy.router", "run a Zenoh router from a zenohd JSON5 config"),
    ("deploy", "backend.deploy.demo", "`deploy demo`: two meshed sites on loopback (routers, PostgreSQL, backends, devices)"),
)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app

    print(f"Rehab console: http://{args.host}:{args.port}", flush=True)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    # access_log off: uvicorn's would print query strings; backend.access logs route templates.
    # No per-message deflate: zlib on every telemetry batch for every viewer (py-spy caught the
    # event loop in it under load) for a few kB/s per viewer on a clinic's LAN.
    uvicorn.run(create_app(), host=args.host, port=args.port, log_level="info", ws="websockets-sansio", access_log=False,
                ws_per_message_deflate=False)
    return 0


def _die_with_parent() -> None:
    # Linux: the child gets SIGTERM when `rehab run` dies, however it dies
    # (uvicorn re-raises the signal that stopped it, skipping our finally).
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _first_admin(settings) -> None:
    """On a machine with no users yet, create ``admin`` with a random password kept in
    a file only its owner can read: the path is printed, the password never is."""
    import os
    import secrets

    from sqlalchemy import func, select

    from backend.database.core import Database, upgrade
    from backend.user.models import User
    from backend.user.schemas import UserCreate
    from backend.user.service import create_user

    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.effective_database_url)
    db = Database(settings.effective_database_url)
    try:
        with db.session() as session:
            if session.scalar(select(func.count()).select_from(User)):
                return
            password = secrets.token_urlsafe(12)
            create_user(session, spec=UserCreate(username="admin", password=password, role="admin", display_name="Administrator"))
            session.commit()
        path = settings.data_dir / "initial-admin-password.txt"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(password + "\n")
        print(f"First start: created user 'admin'; its password is in {path.resolve()} (readable by you only).", flush=True)
    finally:
        db.dispose()


def _run(args: argparse.Namespace) -> int:
    """Start the simulated devices as their own processes, then serve the backend."""
    from backend.config import Settings

    settings = Settings.from_env()
    _first_admin(settings)
    connect = [arg for endpoint in settings.worker_endpoints() for arg in ("--connect", endpoint)]
    children = []
    # Spread over the CPUs, each beside its sessions' workers (hardware.realtime), and
    # ticking apart from the others on its CPU (hardware.phases).
    placements = device_cli.placement_args(list(SIMULATED_DEVICES))
    for (kind, device_id), placement in zip(SIMULATED_DEVICES, placements):
        cmd = [sys.executable, "-m", "hardware.node", "--kind", kind, "--id", device_id, "--site", settings.site, *connect,
               *placement]
        children.append(subprocess.Popen(cmd, preexec_fn=_die_with_parent))
    try:
        return _serve(args)
    finally:
        for child in children:
            child.terminate()
        deadline = time.monotonic() + 3
        for child in children:
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()


def _users(args: argparse.Namespace) -> int:
    """``rehab users create``: the first admin (and any user) from the command line."""
    from pydantic import ValidationError

    from backend.config import Settings
    from backend.database.core import Database, upgrade
    from backend.user.schemas import UserCreate
    from backend.user.service import UserExists, create_user

    password = sys.stdin.readline().rstrip("\n") if args.password_stdin else None
    if not password:
        print("give the password on standard input with --password-stdin", file=sys.stderr)
        return 2
    settings = Settings.from_env()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade(settings.effective_database_url)
    db = Database(settings.effective_database_url)
    try:
        spec = UserCreate(username=args.username, password=password, role=args.role, display_name=args.display_name or "")
        with db.session() as session:
            user = create_user(session, spec=spec)
            session.commit()
            print(f"created {user.role} {user.username!r} (id {user.id})")
    except ValidationError as exc:
        print("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()), file=sys.stderr)
        return 2
    except UserExists:
        print(f"username {args.username!r} is taken", file=sys.stderr)
        return 1
    finally:
        db.dispose()
    return 0


def _db(args: argparse.Namespace) -> int:
    from backend.config import Settings
    from backend.database.core import downgrade, upgrade

    url = Settings.from_env().effective_database_url
    (upgrade if args.action == "upgrade" else downgrade)(url, args.revision)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rehab", description="Rehab console")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (("run", "backend and simulated devices on this machine"), ("serve", "backend only")):
        p = sub.add_parser(name, help=help_text)
        p.add_argument("--host", default="127.0.0.1")
        p.add_argument("--port", type=int, default=8000)
    device_cli.add_arguments(sub.add_parser("device", help="run one simulated device node"))
    domain_modules = {}
    for name, module_name, help_text in DOMAIN_COMMANDS + DEPLOY_COMMANDS:
        domain_modules[name] = importlib.import_module(module_name)
        domain_modules[name].add_arguments(sub.add_parser(name, help=help_text))
    users = sub.add_parser("users", help="manage users").add_subparsers(dest="users_command", required=True)
    create = users.add_parser("create", help="create a user (e.g. the first admin)")
    create.add_argument("--username", required=True)
    create.add_argument("--role", required=True, choices=["admin", "therapist", "viewer"])
    create.add_argument("--display-name", default="")
    create.add_argument("--password-stdin", action="store_true", help="read the password from standard input")
    database = sub.add_parser("db", help="migrate the database (REHAB_DATABASE_URL)")
    database.add_argument("action", choices=["upgrade", "downgrade"])
    database.add_argument("revision", nargs="?", default=None)
    args = parser.parse_args(argv)
    if args.command in domain_modules:
        return domain_modules[args.command].run(args)
    if args.command == "users":
        return _users(args)
    if args.command == "db":
        args.revision = args.revision or ("head" if args.action == "upgrade" else "base")
        return _db(args)
    if args.command == "run":
        return _run(args)
    if args.command == "serve":
        return _serve(args)
    return device_cli.run(args)


if __name__ == "__main__":
    raise SystemExit(main())
