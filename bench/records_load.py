"""Records capacity with processes: the patient endpoints behind nginx, 1 and 2 backends on one PostgreSQL.

    python -m bench.records_load [--backends 1,2] [--step-s 15] [--warmup-s 3]
                                 [--start-rate 50] [--growth 1.5] [--resolution 1.1]
                                 [--max-steps 12] [--p99-limit-ms 50] [--timeline FILE]

One PostgreSQL server (:class:`backend.deploy.postgres.PostgresServer`) and, for
each count N of ``--backends``, a fresh database on it, N backend processes
(``rehab serve``, as :class:`tests.conftest.Backend` starts them) sharing it,
and nginx in front of them over HTTPS (:func:`backend.deploy.nginx.render_nginx_conf`:
the upstream has the N backends, round-robin).  One therapist with 50 patients
logs in once through the proxy; the load is open-loop, half
``GET /api/patients`` and half ``GET /api/patients/{id}``, each one audited, so
every request also writes (the request mix of the earlier one-backend bench).

For each N, after ``--warmup-s`` of load (not counted), a search over request
rates finds the highest one that *passes*: p99 under ``--p99-limit-ms``, no
errors, and the achieved rate within 5 % of the offered one.  Each step runs
``--step-s`` at one rate: the rate grows by ``--growth`` while steps pass, then
is bisected (geometric mean) between the highest pass and the lowest failure
until they are within ``--resolution`` of each other.  A failed step is run
again at its rate, and counts as a failure only if that one fails too (one stall
of this shared VM would otherwise cap the search).  A step stops early once more
than 1 % of its requests were slow or failed (its p99 can then no longer pass),
which keeps an overloaded step from queueing for tens of seconds.

Printed and written to ``bench/results/records_load.json``: per step p50, p99,
errors, the requests each backend served, the CPU per request of the backends,
nginx, PostgreSQL and the load generator, the machine's CPU steal and the cores
that other processes kept busy meanwhile (both from ``/proc/stat``); per N the
highest passing rate; and the ratio of the 2-backend rate to the 1-backend one.
Everything shares the machine (on a 2-core VM the load generator, nginx and
PostgreSQL take cores from the backends): run it when nothing else is busy, and
read the steal and the other processes' cores beside the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import platform
import random
import shutil
import ssl
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
NGINX = "/usr/sbin/nginx"
PATIENTS = 50


class _Connection:
    """A minimal HTTP/1.1 keep-alive client (over TLS here): httpx costs the load
    generator about a millisecond of CPU a request, which on a 2-core machine is
    taken from the servers."""

    def __init__(self, host: str, port: int, cookie: str, ssl_context: ssl.SSLContext | None, idle_limit_s: float):
        self.host, self.port, self.cookie, self.ssl_context = host, port, cookie, ssl_context
        self.idle_limit_s = idle_limit_s
        self.reader = self.writer = None
        self.last_used = 0.0

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    async def get(self, path: str) -> int:
        # A server closes keep-alive connections idle for a while (uvicorn 5 s, nginx
        # 75 s); a browser would open a new one, and so does this client (before sending).
        if self.writer is not None and time.monotonic() - self.last_used > self.idle_limit_s:
            self.close()
        self.last_used = time.monotonic()
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port, ssl=self.ssl_context)
        self.writer.write(
            f"GET {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\nCookie: {self.cookie}\r\nConnection: keep-alive\r\n\r\n".encode()
        )
        status_line = await self.reader.readline()
        status = int(status_line.split()[1])
        length, closing = 0, False
        while True:
            line = await self.reader.readline()
            if line in (b"\r\n", b""):
                break
            name, _, value = line.partition(b":")
            name = name.strip().lower()
            if name == b"content-length":
                length = int(value)
            elif name == b"connection" and value.strip().lower() == b"close":
                closing = True  # nginx ends a connection after its keepalive_requests (1000)
        await self.reader.readexactly(length)
        if closing:
            self.close()
        return status


async def _load(
    url: str,
    cookie: dict,
    patient_ids: list[int],
    rate: float,
    duration_s: float,
    *,
    ssl_context: ssl.SSLContext | None = None,
    slow_ms: float | None = None,
    idle_limit_s: float = 4.0,
    timeline_path: str = "",
) -> dict:
    """``rate`` requests/s for ``duration_s`` (open loop); with ``slow_ms``, stop once
    more than 1 % of the planned requests were slower than it or failed."""
    latencies: list[float] = []
    send_lags: list[float] = []
    timeline: list[tuple[float, float]] = []
    errors: dict[str, int] = {}
    rng = random.Random(0)
    host, port = url.split("//")[1].split(":")
    cookie_header = "; ".join(f"{k}={v}" for k, v in cookie.items())
    idle = [_Connection(host, int(port), cookie_header, ssl_context, idle_limit_s) for _ in range(64)]
    n = int(rate * duration_s)
    budget = None if slow_ms is None else max(1, int(0.01 * n))
    bad = 0

    async def one(path: str) -> None:
        nonlocal bad
        started = time.perf_counter()
        conn = idle.pop() if idle else _Connection(host, int(port), cookie_header, ssl_context, idle_limit_s)
        failed = False
        try:
            status = await asyncio.wait_for(conn.get(path), timeout=10.0)
            if status != 200:
                errors[str(status)] = errors.get(str(status), 0) + 1
                failed = True
            idle.append(conn)
        except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError, ValueError, IndexError) as exc:
            errors[type(exc).__name__] = errors.get(type(exc).__name__, 0) + 1
            conn.close()
            failed = True
        latency = time.perf_counter() - started
        latencies.append(latency)
        timeline.append((started, latency))
        if failed or (slow_ms is not None and latency * 1e3 > slow_ms):
            bad += 1

    tasks = []
    t0 = last_send = time.perf_counter()
    stopped_at_s = None
    for i in range(n):
        if budget is not None and bad > budget:
            stopped_at_s = round(time.perf_counter() - t0, 2)
            break
        # Open loop: requests leave on schedule whether or not earlier ones came back.
        due = t0 + i / rate
        delay = due - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)
        last_send = time.perf_counter()
        send_lags.append(last_send - due)
        path = "/api/patients" if i % 2 == 0 else f"/api/patients/{rng.choice(patient_ids)}"
        tasks.append(asyncio.create_task(one(path)))
    await asyncio.gather(*tasks)
    for conn in idle:
        conn.close()
    lat = np.asarray(latencies) * 1e3
    if timeline_path:
        Path(timeline_path).write_text("".join(f"{a - t0:.4f} {b * 1e3:.2f}\n" for a, b in timeline))
    return {
        "requests": len(tasks),
        # The rate offered on schedule (the generator shares the machine), not counting
        # the last answers' wait.
        "achieved_rate_per_s": round(len(tasks) / (last_send - t0 + 1.0 / rate), 1),
        "p50_ms": round(float(np.percentile(lat, 50)), 2),
        "p99_ms": round(float(np.percentile(lat, 99)), 2),
        "max_ms": round(float(lat.max()), 2),
        # How late the generator itself sent (it shares the machine): not in the latencies.
        "send_lag_p99_ms": round(float(np.percentile(np.asarray(send_lags) * 1e3, 99)), 2),
        "errors": errors,
        "stopped_early_at_s": stopped_at_s,
    }


def _cpu_s(pid: int, *, reaped: bool = False) -> float:
    """User + system CPU time of a process (Linux /proc), seconds; with ``reaped``,
    also that of its children that ended and it waited for."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12]) + (int(fields[13]) + int(fields[14]) if reaped else 0)
    return ticks / os.sysconf("SC_CLK_TCK")


def _tree_cpu_s(pid: int) -> float:
    """CPU time of a process and its descendants (a backend's workers, nginx's worker,
    PostgreSQL's connection processes and autovacuum workers, those that ended too),
    seconds."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                ppid = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry))
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            total += _cpu_s(p, reaped=True)  # a live child counts itself, an ended one in its parent
        except (OSError, IndexError, ValueError):
            continue  # ended meanwhile
        todo.extend(children.get(p, ()))
    return total


def _steal() -> tuple[int, int]:
    """(steal jiffies, all jiffies) of the whole machine so far (``/proc/stat``)."""
    return _machine()[:2]


def _machine() -> tuple[int, int, int]:
    """(steal, all, busy) jiffies of the whole machine so far (``/proc/stat``); busy is
    user, nice and system time (processes'; not irq and softirq time, which the
    loopback traffic of this bench itself causes and no process is charged)."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    return fields[7], sum(fields), fields[0] + fields[1] + fields[2]


def _steal_percent(before: tuple[int, int], after: tuple[int, int]) -> float:
    return round(100.0 * (after[0] - before[0]) / max(1, after[1] - before[1]), 2)


def _tls_files(directory: Path) -> tuple[Path, Path, Path]:
    """A CA and the proxy's certificate for 127.0.0.1 (the CA file verifies it)."""
    from cryptography.hazmat.primitives import serialization

    from backend.deploy.certs import make_ca, make_certificate

    ca_cert, ca_key = make_ca(name="records_load bench CA", days=2)
    cert, key = make_certificate(ca_cert, ca_key, role="backend", site="bench", name="proxy", days=2)
    paths = directory / "ca.crt", directory / "proxy.crt", directory / "proxy.key"
    paths[0].write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
    paths[1].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    paths[2].write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
    paths[2].chmod(0o600)
    return paths


class _Nginx:
    """nginx (Debian's) in front of ``backends`` on ``127.0.0.1:port`` over HTTPS."""

    def __init__(self, directory: Path, *, backends: Sequence[str], port: int, certificate: Path, key: Path,
                 ssl_context: ssl.SSLContext):
        from backend.deploy.nginx import render_nginx_conf

        if not Path(NGINX).exists():
            raise RuntimeError("Debian's nginx is missing: apt-get install nginx (`make test` installs it)")
        directory.mkdir(parents=True, exist_ok=True)
        conf = directory / "rehab.conf"
        conf.write_text(render_nginx_conf(runtime_dir=str(directory), certificate=str(certificate),
                                          certificate_key=str(key), backends=list(backends), port=port))
        self.error_log = directory / "error.log"
        self.url = f"https://127.0.0.1:{port}"
        self.process = subprocess.Popen([NGINX, "-p", str(directory), "-c", str(conf), "-e", str(self.error_log)],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        import httpx

        deadline = time.monotonic() + 20
        with httpx.Client(base_url=self.url, verify=ssl_context, timeout=10.0) as client:
            while True:
                try:
                    if client.get("/api/health").status_code == 200:
                        return
                except httpx.TransportError:
                    pass
                if self.process.poll() is not None or time.monotonic() > deadline:
                    self.close()
                    log = self.error_log.read_text() if self.error_log.exists() else ""
                    raise RuntimeError(f"nginx did not proxy /api/health within 20 s:\n{log}")
                time.sleep(0.1)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()  # nginx's fast shutdown, its worker with it
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()


def _start_backend(site: str, database_url: str, user_ids: dict | None):
    """A :class:`tests.conftest.Backend` whose process is ended if any of its start-up
    fails (Backend kills it only when it does not answer; its users, patient or
    login may fail after): a bench has no fixture to close it, and the process
    would outlive the run."""
    from tests.conftest import Backend

    backend = Backend.__new__(Backend)
    try:
        backend.__init__(site, database_url=database_url, user_ids=user_ids)
    except BaseException:
        process = getattr(backend, "process", None)
        if process is not None and process.poll() is None:
            process.kill()
            process.wait(timeout=10)
        raise
    return backend


def _served(backends, offsets: list[int]) -> list[int]:
    """Requests each backend logged (``backend.access``) since ``offsets`` (bytes of its log)."""
    return [b.log_text().encode()[o:].count(b" backend.access ") for b, o in zip(backends, offsets)]


def _log_offsets(backends) -> list[int]:
    return [len(b.log_text().encode()) for b in backends]


def _step(ctx: dict, rate: float, duration_s: float, p99_limit_ms: float, timeline_path: str = "", *,
          stop_early: bool = True) -> dict:
    """One step at ``rate``: latencies, errors, CPU per component, steal; passed or not."""
    backends, pg, nginx = ctx["backends"], ctx["pg"], ctx["nginx"]
    offsets = _log_offsets(backends)
    cpu0 = ([_tree_cpu_s(b.process.pid) for b in backends], _tree_cpu_s(nginx.process.pid), _tree_cpu_s(pg.pid),
            time.process_time())
    machine0, wall0 = _machine(), time.monotonic()
    result = asyncio.run(_load(nginx.url, ctx["cookie"], ctx["patient_ids"], rate, duration_s, ssl_context=ctx["ssl"],
                               slow_ms=p99_limit_ms if stop_early else None, idle_limit_s=60.0,
                               timeline_path=timeline_path))
    machine1, wall1 = _machine(), time.monotonic()
    cpu1 = ([_tree_cpu_s(b.process.pid) for b in backends], _tree_cpu_s(nginx.process.pid), _tree_cpu_s(pg.pid),
            time.process_time())
    time.sleep(0.2)  # a backend writes its access line just after it answered
    n = max(1, result["requests"])
    per_request = lambda a, b: round((b - a) / n * 1e3, 2)  # noqa: E731 - ms of CPU per request
    ours = sum(cpu1[0]) - sum(cpu0[0]) + sum(cpu1[1:]) - sum(cpu0[1:])
    passed = (result["p99_ms"] < p99_limit_ms and not result["errors"] and result["stopped_early_at_s"] is None
              and result["achieved_rate_per_s"] >= 0.95 * rate)
    return {
        "rate_per_s": rate,
        **result,
        "passed": passed,
        "requests_per_backend": _served(backends, offsets),
        "cpu_ms_per_request": {
            "backends": [per_request(a, b) for a, b in zip(cpu0[0], cpu1[0])],
            "nginx": per_request(cpu0[1], cpu1[1]),
            "postgresql": per_request(cpu0[2], cpu1[2]),
            "load_generator": per_request(cpu0[3], cpu1[3]),
        },
        "cpu_steal_percent": _steal_percent(machine0[:2], machine1[:2]),
        # Cores that processes outside this bench kept busy meanwhile (other jobs on the VM).
        "other_processes_cores": round(max(0.0, (machine1[2] - machine0[2]) / os.sysconf("SC_CLK_TCK") - ours)
                                       / (wall1 - wall0), 2),
    }


def _search(measure: Callable[[float], dict], *, start_rate: float, growth: float, resolution: float,
            max_steps: int, min_rate: float = 5.0, max_rate: float = 5000.0) -> tuple[float | None, list[dict]]:
    """The highest passing rate: grow by ``growth`` while steps pass (shrink while they
    fail), then bisect between the highest pass and the lowest failure until they are
    within ``resolution`` (a ratio) of each other, or ``max_steps`` were run.

    A failure counts once a second step at its rate fails too: on a shared VM one
    stall (another job, the host) fails a step at any rate, and would cap the search
    there.  A pass is not repeated (a stall only ever makes a step fail).

    >>> limit = 180.0
    >>> best, steps = _search(lambda r: {"rate_per_s": r, "passed": r <= limit}, start_rate=50,
    ...                       growth=1.5, resolution=1.1, max_steps=20)
    >>> [s["rate_per_s"] for s in steps], best
    ([50.0, 75.0, 112.0, 168.0, 252.0, 252.0, 206.0, 206.0, 186.0, 186.0, 177.0], 177.0)
    >>> stalled = iter([True, False, True, True, False, False])  # 75/s once stalled
    >>> best, steps = _search(lambda r: {"rate_per_s": r, "passed": next(stalled)}, start_rate=50,
    ...                       growth=1.5, resolution=1.1, max_steps=6)
    >>> [(s["rate_per_s"], s["passed"]) for s in steps], best
    ([(50.0, True), (75.0, False), (75.0, True), (112.0, True), (168.0, False), (168.0, False)], 112.0)
    """
    steps: list[dict] = []
    best = worst = None  # the highest passing rate, the lowest failing one
    rate = float(round(start_rate))
    while len(steps) < max_steps:
        step = measure(rate)
        if not step["passed"] and len(steps) < max_steps - 1:
            steps.append(step)
            step = {**measure(rate), "repeat": True}  # the confirmation (or not) of that failure
        steps.append(step)
        if step["passed"]:
            best = rate if best is None else max(best, rate)
        else:
            worst = rate if worst is None else min(worst, rate)
        if best is not None and worst is not None:
            if worst / best <= resolution:
                break
            rate = float(round(math.sqrt(best * worst)))
            if rate in (best, worst):
                break
        elif worst is None:
            rate = float(round(rate * growth))
            if rate > max_rate:
                break
        else:
            rate = float(round(rate / growth))
            if rate < min_rate:
                break
    return best, steps


def _configuration(count: int, pg, tls: tuple[Path, Path, Path], work: Path, *, step_s: float,
                   warmup_s: float, start_rate: float, growth: float, resolution: float, max_steps: int,
                   p99_limit_ms: float, timeline: str, log: Callable[[str], None]) -> dict:
    """``count`` backends on a fresh database of ``pg``, behind nginx: the search."""
    import httpx

    from tests.conftest import PASSWORD, free_port

    url = pg.create_database()
    site = f"load{os.urandom(3).hex()}"
    started = time.monotonic()
    backends: list = []  # tests.conftest.Backend
    nginx = None
    ca, cert, key = tls
    ssl_context = ssl.create_default_context(cafile=str(ca))
    try:
        for _ in range(count):
            # One site, one database: the users are the first backend's.
            backends.append(_start_backend(site, url, backends[0].user_ids if backends else None))
        log(f"{count} backend(s) up in {time.monotonic() - started:.1f} s")
        first = backends[0]
        have = [p["id"] for p in first.client.get("/api/patients").json()]
        for i in range(PATIENTS - len(have)):  # each Backend made one: 50 in all, whatever the count
            r = first.client.post(
                "/api/patients",
                json={"name": f"Load Patient {i:02d}", "birth_date": "1960-01-01", "sex": "other", "height_m": 1.7, "mass_kg": 70},
            )
            r.raise_for_status()
        ids = [p["id"] for p in first.client.get("/api/patients").json()]
        nginx = _Nginx(work / f"nginx-{count}", backends=[f"127.0.0.1:{b.http_port}" for b in backends],
                       port=free_port(), certificate=cert, key=key, ssl_context=ssl_context)
        # One login through the proxy: its cookie must be good on every backend behind it
        # (the login sessions live in the shared database; each backend caches them 2 s).
        with httpx.Client(base_url=nginx.url, verify=ssl_context, timeout=30.0) as client:
            r = client.post("/api/auth/login", json={"username": "therapist", "password": PASSWORD})
            r.raise_for_status()
            cookie = dict(client.cookies)
        ctx = {"backends": backends, "pg": pg, "nginx": nginx, "cookie": cookie, "patient_ids": ids, "ssl": ssl_context}
        if warmup_s > 0:
            # Not measured: the first requests open the TLS connections and fill the
            # connection pools, the statement caches and PostgreSQL's prepared statements.
            _step(ctx, start_rate, warmup_s, p99_limit_ms, stop_early=False)
        steal0 = _steal()
        t0 = time.monotonic()

        def measure(rate: float) -> dict:
            step = _step(ctx, rate, step_s, p99_limit_ms,
                         timeline.replace("{backends}", str(count)).replace("{rate}", f"{rate:g}") if timeline else "")
            log(f"  {count} backend(s) {rate:6.0f}/s (sent {step['achieved_rate_per_s']:6.1f}/s): p50 {step['p50_ms']:7.2f} ms  p99 {step['p99_ms']:8.2f} ms"
                f"  errors {sum(step['errors'].values())}  steal {step['cpu_steal_percent']:.1f} %"
                f"  others {step['other_processes_cores']:.2f} cores"
                f"  {'pass' if step['passed'] else 'FAIL'}{'' if step['stopped_early_at_s'] is None else ' (stopped early)'}")
            time.sleep(1.0 if step["passed"] else 3.0)  # let an overloaded step's queues drain
            return step

        best, steps = _search(measure, start_rate=start_rate, growth=growth, resolution=resolution, max_steps=max_steps)
        return {
            "backends": count,
            "max_rate_per_s": best,
            "cpu_steal_percent": _steal_percent(steal0, _steal()),
            "other_processes_cores_mean": round(float(np.mean([s["other_processes_cores"] for s in steps])), 2),
            "search_s": round(time.monotonic() - t0, 1),
            "steps": steps,
        }
    finally:
        if nginx is not None:
            nginx.close()
        for b in reversed(backends):
            b.close()
            shutil.rmtree(b.data_dir, ignore_errors=True)


def run(*, backends: Sequence[int] = (1, 2), step_s: float = 15.0, warmup_s: float = 3.0, start_rate: float = 50.0,
        growth: float = 1.5, resolution: float = 1.1, max_steps: int = 12, p99_limit_ms: float = 50.0,
        timeline: str = "", log: Callable[[str], None] = print) -> dict:
    """The whole bench (see the module's docstring); returns the result that :func:`main` writes.

    Parameters
    ----------
    backends : sequence of int
        Backend counts to measure, each behind its own nginx on a fresh database.
    step_s, warmup_s : float
        Length of each measured step and of the warm-up before a count's first one.
    start_rate, growth, resolution : float
        The search (:func:`_search`): first rate [requests/s], growth factor while
        steps pass, and the ratio at which the bisection stops.
    max_steps : int
        At most this many steps per count.
    p99_limit_ms : float
        A step passes with its p99 under this, no errors and its rate achieved.
    timeline : str
        Write ``start_s latency_ms`` per request of each step to this file name
        (``{backends}`` and ``{rate}`` replaced).
    log : callable
        Progress lines.
    """
    from backend.deploy.postgres import PostgresServer
    from tests.conftest import free_port  # the ports the Backends take too

    started = time.monotonic()
    steal0 = _steal()
    work = Path(tempfile.mkdtemp(prefix="rehab-records-load-"))
    pg = PostgresServer(free_port())
    try:
        tls = _tls_files(work)
        configurations = [
            _configuration(n, pg, tls, work, step_s=step_s, warmup_s=warmup_s, start_rate=start_rate, growth=growth,
                           resolution=resolution, max_steps=max_steps, p99_limit_ms=p99_limit_ms, timeline=timeline, log=log)
            for n in backends
        ]
    finally:
        pg.stop()
        shutil.rmtree(work, ignore_errors=True)
    rates = {c["backends"]: c["max_rate_per_s"] for c in configurations}
    ratio = round(rates[2] / rates[1], 2) if rates.get(1) and rates.get(2) is not None else None
    return {
        "benchmark": "records_load",
        "when_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
        "topology": "load generator -> nginx (HTTPS, round-robin upstream) -> N backend processes (rehab serve)"
                    " -> one PostgreSQL database; all on this machine",
        "request_mix": "open loop; half GET /api/patients, half GET /api/patients/{id} of 50 patients; each audited",
        "step_s": step_s,
        "warmup_s": warmup_s,
        "search": {"start_rate_per_s": start_rate, "growth": growth, "resolution": resolution, "max_steps": max_steps},
        "targets": {"p99_ms": p99_limit_ms, "errors": 0},
        "max_rate_per_s": {str(k): v for k, v in rates.items()},
        "ratio_2_to_1": ratio,
        "cpu_steal_percent": _steal_percent(steal0, _steal()),
        "duration_s": round(time.monotonic() - started, 1),
        "configurations": configurations,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backends", default="1,2", help="backend counts, comma-separated")
    parser.add_argument("--step-s", type=float, default=15.0, help="length of each measured rate")
    parser.add_argument("--warmup-s", type=float, default=3.0, help="load before a count's first step, not counted")
    parser.add_argument("--start-rate", type=float, default=50.0, help="first rate of the search, requests/s")
    parser.add_argument("--growth", type=float, default=1.5, help="rate factor while steps pass")
    parser.add_argument("--resolution", type=float, default=1.1, help="stop when fail/pass rates are within this ratio")
    parser.add_argument("--max-steps", type=int, default=12, help="at most this many steps per backend count")
    parser.add_argument("--p99-limit-ms", type=float, default=50.0)
    parser.add_argument("--timeline", default="", help="write 'start_s latency_ms' per request ({backends}, {rate} replaced)")
    args = parser.parse_args(argv)
    result = run(backends=[int(n) for n in args.backends.split(",")], step_s=args.step_s, warmup_s=args.warmup_s,
                 start_rate=args.start_rate, growth=args.growth, resolution=args.resolution, max_steps=args.max_steps,
                 p99_limit_ms=args.p99_limit_ms, timeline=args.timeline)
    print(json.dumps({k: result[k] for k in ("max_rate_per_s", "ratio_2_to_1", "cpu_steal_percent", "duration_s")}, indent=2))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "records_load.json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
