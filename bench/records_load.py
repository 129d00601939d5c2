"""Patient list and profile endpoints under a loopback load, on SQLite and PostgreSQL.

    python -m bench.records_load [--rate 200] [--duration-s 60] [--db sqlite,postgresql]
                                 [--warmup-s 2] [--timeline FILE]

For each database: a backend process (uvicorn, as `rehab serve` runs it), one
therapist with 50 patients, then an open-loop load of ``--rate`` requests per
second for ``--duration-s`` (half `GET /api/patients`, half
`GET /api/patients/{id}`, each one audited, so every request also writes).
After ``--warmup-s`` of the same load, not counted, prints p50, p99, errors and
the backend's CPU time per request for each database.  Target: p99 < 50 ms,
0 errors.  The load generator shares the machine: on a 2-core machine, run it
when nothing else is busy.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import random
import time
import uuid
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


class _Connection:
    """A minimal HTTP/1.1 keep-alive client: httpx costs the load generator about a
    millisecond of CPU a request, which on a 2-core machine is taken from the server."""

    def __init__(self, host: str, port: int, cookie: str):
        self.host, self.port, self.cookie = host, port, cookie
        self.reader = self.writer = None
        self.last_used = 0.0

    async def get(self, path: str) -> int:
        # uvicorn closes keep-alive connections idle for 5 s; a browser would open a
        # new one, and so does this client (before, not after, sending).
        if self.writer is not None and time.monotonic() - self.last_used > 4.0:
            self.writer.close()
            self.writer = None
        self.last_used = time.monotonic()
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        self.writer.write(
            f"GET {path} HTTP/1.1\r\nHost: {self.host}\r\nCookie: {self.cookie}\r\nConnection: keep-alive\r\n\r\n".encode()
        )
        status_line = await self.reader.readline()
        status = int(status_line.split()[1])
        length = 0
        while True:
            line = await self.reader.readline()
            if line in (b"\r\n", b""):
                break
            name, _, value = line.partition(b":")
            if name.lower() == b"content-length":
                length = int(value)
        await self.reader.readexactly(length)
        return status


async def _load(url: str, cookie: dict, patient_ids: list[int], rate: float, duration_s: float, timeline_path: str = "") -> dict:
    latencies: list[float] = []
    timeline: list[tuple[float, float]] = []
    errors: dict[str, int] = {}
    rng = random.Random(0)
    host, port = url.split("//")[1].split(":")
    cookie_header = "; ".join(f"{k}={v}" for k, v in cookie.items())
    idle = [_Connection(host, int(port), cookie_header) for _ in range(64)]

    async def one(path: str) -> None:
        started = time.perf_counter()
        conn = idle.pop() if idle else _Connection(host, int(port), cookie_header)
        try:
            status = await asyncio.wait_for(conn.get(path), timeout=10.0)
            if status != 200:
                errors[str(status)] = errors.get(str(status), 0) + 1
            idle.append(conn)
        except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError, ValueError, IndexError) as exc:
            errors[type(exc).__name__] = errors.get(type(exc).__name__, 0) + 1
        latencies.append(time.perf_counter() - started)
        timeline.append((started, time.perf_counter() - started))

    tasks = []
    t0 = time.perf_counter()
    n = int(rate * duration_s)
    for i in range(n):
        # Open loop: requests leave on schedule whether or not earlier ones came back.
        delay = t0 + i / rate - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)
        path = "/api/patients" if i % 2 == 0 else f"/api/patients/{rng.choice(patient_ids)}"
        tasks.append(asyncio.create_task(one(path)))
    await asyncio.gather(*tasks)
    elapsed = time.perf_counter() - t0
    for conn in idle:
        if conn.writer is not None:
            conn.writer.close()
    lat = np.asarray(latencies) * 1e3
    if timeline_path:
        Path(timeline_path).write_text("".join(f"{a - t0:.4f} {b * 1e3:.2f}\n" for a, b in timeline))
    return {
        "requests": n,
        "achieved_rate_per_s": round(n / elapsed, 1),
        "p50_ms": round(float(np.percentile(lat, 50)), 2),
        "p99_ms": round(float(np.percentile(lat, 99)), 2),
        "max_ms": round(float(lat.max()), 2),
        "errors": errors,
    }


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a process (Linux /proc), seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _run_one(database: str, rate: float, duration_s: float, warmup_s: float, timeline_path: str) -> dict:
    from tests.conftest import Backend

    pg = None
    url = ""
    if database == "postgresql":
        from tests.conftest import free_port
        from tests.pg import PostgresServer

        pg = PostgresServer(free_port())
        url = pg.create_database()
    backend = Backend(f"load{uuid.uuid4().hex[:6]}", database_url=url)
    try:
        ids = [backend.patient_id]
        for i in range(49):
            r = backend.client.post(
                "/api/patients",
                json={"name": f"Load Patient {i:02d}", "birth_date": "1960-01-01", "sex": "other", "height_m": 1.7, "mass_kg": 70},
            )
            ids.append(r.json()["id"])
        cookie = dict(backend.client.cookies)
        if warmup_s > 0:
            # Not measured: the first requests fill the connection pool, the
            # statement caches and PostgreSQL's prepared statements.
            asyncio.run(_load(backend.url, cookie, ids, rate, warmup_s))
        cpu_before = _cpu_s(backend.process.pid)
        result = asyncio.run(_load(backend.url, cookie, ids, rate, duration_s, timeline_path.replace("{db}", database)))
        result["server_cpu_ms_per_request"] = round((_cpu_s(backend.process.pid) - cpu_before) / result["requests"] * 1e3, 2)
    finally:
        backend.close()
        if pg is not None:
            pg.stop()
    return {"database": database, **result}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--db", default="sqlite,postgresql")
    parser.add_argument("--warmup-s", type=float, default=2.0, help="load before the measured run, not counted")
    parser.add_argument("--timeline", default="", help="write 'start_s latency_ms' per request to this file ({db} = database)")
    args = parser.parse_args(argv)
    runs = [_run_one(db.strip(), args.rate, args.duration_s, args.warmup_s, args.timeline) for db in args.db.split(",")]
    result = {
        "benchmark": "records_load",
        "when_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
        "rate_per_s": args.rate,
        "duration_s": args.duration_s,
        "warmup_s": args.warmup_s,
        "runs": runs,
        "targets": {"p99_ms": 50, "errors": 0},
        "meets_targets": all(r["p99_ms"] < 50 and not r["errors"] for r in runs),
    }
    print(json.dumps(result, indent=2))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "records_load.json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
