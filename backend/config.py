"""Settings of a backend node, from environment variables (prefix ``REHAB_``).

Defaults are the embedded set-up: the backend's own Zenoh session is a router
listening on loopback, the site is ``demo``.  Scaling out is configuration
only: ``REHAB_ZENOH_MODE=client`` / ``peer`` with ``REHAB_ZENOH_CONNECT`` naming
the clinic's ``zenohd`` routers.

In a router mesh with mutual TLS (``deploy/README.md``) the backend presents its
certificate: ``REHAB_ZENOH_TLS_CA`` (the root CA), ``REHAB_ZENOH_TLS_CERT`` and
``REHAB_ZENOH_TLS_KEY`` (its own pair, ``rehab certs issue --role backend``), with
``REHAB_ZENOH_MODE=client`` and ``REHAB_ZENOH_CONNECT=tls/HOST:PORT``.  The web
process's Zenoh session gets them explicitly, from :attr:`Settings.zenoh_tls`
(``make_config(tls=settings.zenoh_tls)`` in :mod:`backend.app`); its children
(session workers, recorders, 3-D viewer) inherit its environment and read the
same variables themselves (:func:`hardware.zenoh_config.make_config`'s default).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from hardware.zenoh_config import DEFAULT_ROUTER_ENDPOINT, TlsFiles, tls_from_env

__all__ = ["Settings"]


def _split(value: str) -> list[str]:
    return [part.strip() for part in value.split(",") if part.strip()]


@dataclass(frozen=True)
class Settings:
    """Backend settings; :meth:`from_env` reads them from ``REHAB_*`` variables."""

    site: str = "demo"
    zenoh_mode: str = "router"
    zenoh_listen: list[str] = field(default_factory=lambda: [DEFAULT_ROUTER_ENDPOINT])
    zenoh_connect: list[str] = field(default_factory=list)
    # The node's TLS files (REHAB_ZENOH_TLS_*). Read here to refuse a mode that would
    # bypass the router's ACL, and passed to the web process's Zenoh session; the
    # child processes' sessions read the same variables from their inherited environment.
    zenoh_tls: TlsFiles | None = None
    frontend_dir: Path = Path(__file__).resolve().parent.parent / "frontend" / "dist"
    rig_profile: str = "seed-002"
    # Where SQLite and the recordings live unless configured otherwise.
    data_dir: Path = Path("data")
    # Any SQLAlchemy URL; empty means SQLite in data_dir.
    database_url: str = ""
    # The session cookie is Secure on every HTTPS request (X-Forwarded-Proto from a
    # trusted proxy counts); this forces it also behind a TLS proxy uvicorn does not trust.
    cookie_secure: bool = False
    # An engineer's switch: simulated rigs accept gains outside the stable region.
    allow_unstable_on_simulators: bool = False
    # FastAPI's OpenTelemetry spans and metrics: off unless a clinic collects them
    # (they cost about a tenth of a request's time even with no exporter).
    opentelemetry: bool = False
    # Threads serving the synchronous routes (database work). More than a few only
    # adds GIL contention; raise it for a PostgreSQL server far away.
    worker_threads: int = 8
    # Processes for analyses (stability maps, fits, designs), off the web process.
    compute_workers: int = 1
    # Session workers kept ready, Zenoh open, beyond the running sessions'
    # (backend.session.worker_pool). 0: a new worker per session, ended with it.
    spare_workers: int = 1
    # Session recorders likewise (backend.recording.process.RecorderPool): a start
    # then adds no Zenoh client to the router. 0: a new recorder per session.
    spare_recorders: int = 1
    inactivity_timeout_s: float = 30 * 60
    absolute_lifetime_s: float = 12 * 3600
    # A device whose state frames stop for this long faults its session.
    link_timeout_s: float = 0.5
    # The cable robot's 3-D view (viser) listens on loopback on this port.
    viser_port: int = 8081
    # A session starts only with this much free space for its recording [MB]: a knee
    # session with EMG writes about 30 kB/s, so 100 MB is nearly an hour of it.
    min_free_recording_mb: float = 100.0

    def __post_init__(self) -> None:
        if self.zenoh_tls is not None and self.zenoh_mode != "client":
            # A peer links to other peers directly and a router is its own: both past
            # the site router's access control, which is the point of the certificates.
            raise ValueError(
                f"REHAB_ZENOH_TLS_* are set but REHAB_ZENOH_MODE is {self.zenoh_mode!r}: over TLS the backend must be"
                " a Zenoh client of its site's router (REHAB_ZENOH_MODE=client, REHAB_ZENOH_CONNECT=tls/HOST:PORT)"
            )
        if self.zenoh_tls is not None and (not self.zenoh_connect or any(not e.startswith("tls/") for e in self.zenoh_connect)):
            raise ValueError(f"REHAB_ZENOH_TLS_* are set: REHAB_ZENOH_CONNECT must name the site's router as tls/HOST:PORT,"
                             f" not {self.zenoh_connect}")

    @property
    def effective_database_url(self) -> str:
        return self.database_url or f"sqlite:///{(self.data_dir / 'rehab.db').resolve()}"

    @property
    def recordings_dir(self) -> Path:
        return self.data_dir / "recordings"

    def worker_endpoints(self) -> list[str]:
        """Where a session worker process connects: this node's own router, else its routers.

        Of the router's own endpoints one is enough, a stream one if it has one (a
        second link to the same router is refused, and UDP is for devices that need it).

        Examples
        --------
        >>> Settings(zenoh_listen=["udp/0.0.0.0:7448", "tcp/0.0.0.0:7447"]).worker_endpoints()
        ['tcp/127.0.0.1:7447']
        """
        if self.zenoh_mode == "router" and self.zenoh_listen:
            own = [e.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]") for e in self.zenoh_listen]
            return [next((e for e in own if not e.startswith("udp/")), own[0])]
        return list(self.zenoh_connect)

    @classmethod
    def from_env(cls, **overrides) -> "Settings":
        env = os.environ
        values: dict = {}
        if "REHAB_SITE" in env:
            values["site"] = env["REHAB_SITE"]
        if "REHAB_ZENOH_MODE" in env:
            values["zenoh_mode"] = env["REHAB_ZENOH_MODE"]
        if "REHAB_ZENOH_LISTEN" in env:
            values["zenoh_listen"] = _split(env["REHAB_ZENOH_LISTEN"])
        if "REHAB_ZENOH_CONNECT" in env:
            values["zenoh_connect"] = _split(env["REHAB_ZENOH_CONNECT"])
        values["zenoh_tls"] = tls_from_env(env)
        if "REHAB_FRONTEND_DIR" in env:
            values["frontend_dir"] = Path(env["REHAB_FRONTEND_DIR"])
        if "REHAB_RIG_PROFILE" in env:
            values["rig_profile"] = env["REHAB_RIG_PROFILE"]
        if "REHAB_DATA_DIR" in env:
            values["data_dir"] = Path(env["REHAB_DATA_DIR"])
        if "REHAB_DATABASE_URL" in env:
            values["database_url"] = env["REHAB_DATABASE_URL"]
        if "REHAB_COOKIE_SECURE" in env:
            values["cookie_secure"] = env["REHAB_COOKIE_SECURE"].lower() in ("1", "true", "yes")
        if "REHAB_COMPUTE_WORKERS" in env:
            values["compute_workers"] = int(env["REHAB_COMPUTE_WORKERS"])
        if "REHAB_SPARE_WORKERS" in env:
            values["spare_workers"] = int(env["REHAB_SPARE_WORKERS"])
        if "REHAB_SPARE_RECORDERS" in env:
            values["spare_recorders"] = int(env["REHAB_SPARE_RECORDERS"])
        if "REHAB_WORKER_THREADS" in env:
            values["worker_threads"] = int(env["REHAB_WORKER_THREADS"])
        if "REHAB_OPENTELEMETRY" in env:
            values["opentelemetry"] = env["REHAB_OPENTELEMETRY"] == "1"
        if "REHAB_ALLOW_UNSTABLE_GAINS_ON_SIMULATORS" in env:
            values["allow_unstable_on_simulators"] = env["REHAB_ALLOW_UNSTABLE_GAINS_ON_SIMULATORS"] == "1"
        if "REHAB_VISER_PORT" in env:
            values["viser_port"] = int(env["REHAB_VISER_PORT"])
        if "REHAB_MIN_FREE_RECORDING_MB" in env:
            values["min_free_recording_mb"] = float(env["REHAB_MIN_FREE_RECORDING_MB"])
        for name in ("inactivity_timeout_s", "absolute_lifetime_s"):
            if f"REHAB_{name.upper()}" in env:
                values[name] = float(env[f"REHAB_{name.upper()}"])
        values.update(overrides)
        return cls(**values)
