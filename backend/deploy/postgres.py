"""A PostgreSQL server of one's own, from Debian's packages: the tests' and ``rehab deploy demo``'s.

:class:`PostgresServer` runs ``initdb`` in a directory, starts the server there
with ``pg_ctl`` on a loopback port (its unix socket in the same directory, so it
never touches ``/var/run/postgresql``), and stops it.  Authentication is
``trust``: loopback only, for tests and demos, never a clinic's database.  As
root, the server runs as the ``postgres`` user (initdb refuses root), so that
user must be able to reach the directory.
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import tempfile
import uuid
from pathlib import Path

__all__ = ["PostgresServer", "pg_bin"]


def pg_bin(name: str) -> str:
    """The path of PostgreSQL's program ``name`` (the newest installed version's).

    Raises
    ------
    RuntimeError
        If Debian's postgresql package is not installed.
    """
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    if not found:
        raise RuntimeError(f"PostgreSQL's {name} not found: install Debian's postgresql package (`make test` does)")
    return found[-1]


class PostgresServer:
    """A running PostgreSQL server listening on ``127.0.0.1:port``.

    Parameters
    ----------
    port : int
        A free loopback port.
    directory : path, optional
        Where the cluster (``data/``), the log and the socket go; created if
        missing.  Without one, a temporary directory that :meth:`stop` removes.

    Raises
    ------
    RuntimeError
        If PostgreSQL is not installed, the ``postgres`` user cannot reach the
        directory, or a PostgreSQL program failed (with its message).
    """

    def __init__(self, port: int, directory: str | os.PathLike | None = None):
        self.port = port
        self._temporary = directory is None
        self.dir = Path(tempfile.mkdtemp(prefix="rehab-pg-")) if directory is None else Path(directory)
        self.dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.data = self.dir / "data"
        self.log = self.dir / "log"
        self._as_postgres = os.geteuid() == 0
        if self._as_postgres:
            shutil.chown(self.dir, "postgres", "postgres")
            if subprocess.run(["runuser", "-u", "postgres", "--", "test", "-w", str(self.dir)], capture_output=True).returncode:
                raise RuntimeError(f"the postgres user cannot reach {self.dir}: every directory above it must be"
                                   " searchable by that user (e.g. choose one under /tmp)")
        self._run(pg_bin("initdb"), "-D", str(self.data), "-A", "trust", "-U", "postgres", "--no-sync", "-E", "UTF8")
        # fsync off: a test's or a demo's data is not worth keeping through a crash.
        options = f"-p {port} -k {self.dir} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=200"
        self._run(pg_bin("pg_ctl"), "-D", str(self.data), "-o", options, "-l", str(self.log), "-w", "start")

    def _run(self, *cmd: str) -> None:
        if self._as_postgres:
            cmd = ("runuser", "-u", "postgres", "--", *cmd)
        result = subprocess.run(cmd, capture_output=True, timeout=120)
        if result.returncode:
            name = Path(cmd[4] if self._as_postgres else cmd[0]).name
            raise RuntimeError(f"{name} failed ({result.returncode}): {result.stderr.decode(errors='replace').strip()}")

    @property
    def pid(self) -> int | None:
        """The server's (postmaster's) process id, None once it has stopped."""
        try:
            return int((self.data / "postmaster.pid").read_text().split("\n", 1)[0])
        except (FileNotFoundError, ValueError):
            return None

    def create_database(self, name: str | None = None) -> str:
        """A new empty database (a random name by default); returns its SQLAlchemy URL (psycopg 3)."""
        name = name or f"rehab_{uuid.uuid4().hex[:12]}"
        self._run(pg_bin("createdb"), "-h", "127.0.0.1", "-p", str(self.port), "-U", "postgres", name)
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{name}"

    def stop(self, mode: str = "immediate") -> None:
        """Stop the server (``pg_ctl stop -m mode``); a temporary directory goes with it.

        ``immediate`` skips the shutdown checkpoint (tests keep nothing), ``fast``
        leaves the cluster clean.
        """
        try:
            self._run(pg_bin("pg_ctl"), "-D", str(self.data), "-m", mode, "stop")
        finally:
            if self._temporary:
                shutil.rmtree(self.dir, ignore_errors=True)
