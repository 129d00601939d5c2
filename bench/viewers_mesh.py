"""Fifty viewers of one 10 ms session through the router mesh, against none and against fifty on its own backend.

Brings up ``rehab deploy demo`` (two sites, a and b, on loopback: an mTLS+ACL
Zenoh router each, meshed; one PostgreSQL; a backend and three simulated
devices per site), makes a therapist and a patient assigned to them, starts one
session on site a's ``--device`` (the cable robot by default, or the knee
exoskeleton: both run a 10 ms period) and runs three phases of ``--phase-s``
each, in one run, on that one session:

1. *baseline*: no viewer;
2. *mesh*: ``--viewers`` WebSocket viewers of ``/api/sessions/<id>/stream`` on
   site **b**'s backend, which relays the session from Zenoh
   (:mod:`backend.session.remote_stream`);
3. *local*: as many viewers on site **a**'s backend, which runs the session.

The viewers are asyncio WebSocket clients on one event loop in a thread of
this process (the bench's CPU and its loop's lag are reported, to show the
clients are not the limit). Each viewer phase starts once every viewer has its
first telemetry message and a second has passed (the connections' own cost,
and the deadlines missed meanwhile, are reported apart as the ramp).

Measured per phase, from ``GET /api/sessions/{id}`` counters before and after
(as :mod:`bench.clinic_soak` reads them) and ``/proc``:

* the session's frames and missed deadlines in the phase, misses per 1000
  frames, and its period error p99 (cumulative over the session so far: the
  worker keeps one histogram);
* per viewer, telemetry messages (updates) per second over the phase: min and
  p50, and the longest gap between two updates;
* the CPU of each backend's web process (``/proc/<pid>/stat`` utime+stime), of
  the rest of its process group (session worker, recorder, 3-D viewer), of the
  routers and of this process, as cores; the machine's busy cores and CPU steal
  (``/proc/stat``);
* CPU per viewer: the watched backend's web process's cores in the phase minus
  in the baseline, divided by the viewers, in % of one core (also for both
  backends' process groups together).

Targets (``meets_targets``):

* the session runs through every phase (no fault);
* missed deadlines in a viewer phase not above the baseline's: the phase's
  count is at most the upper end of the baseline count's 95 % Poisson interval
  (exact), scaled by the two phases' frame ratio;
* every viewer gets at least 20 updates a second in each viewer phase, and
  every viewer connects;
* CPU per viewer: reported, no target.

    python -m bench.viewers_mesh [--phase-s 30] [--viewers 50] [--device cable-1] [--keep-dir]

The results go to ``bench/results/viewers_mesh.json`` (``--out`` to choose).
Everything runs on this machine (on a 2-core VM two routers, two backends, six
devices, PostgreSQL and the viewers share it): read the steal and the busy
cores beside the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import concurrent.futures
import json
import os
import platform
import queue
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import httpx
import websockets

from bench import write_result

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
START_TIMEOUT_S = 300.0  # the demo on a busy 2-core VM: tens of seconds, generous here
STOP_TIMEOUT_S = 120.0
MIN_UPDATES_PER_S = 20.0
THERAPIST = ("bench-viewers", "bench-viewers-password")
SESSION_BODIES = {  # the tests' start bodies (tests/integration/test_clinical_review.py)
    "cable-1": {"device_id": "cable-1", "mode": "active-resistive"},
    "exo-1": {"device_id": "exo-1", "mode": "active-assisted"},
}
_CLK_TCK = os.sysconf("SC_CLK_TCK")


# -- /proc ------------------------------------------------------------------------------
def _proc_stat(pid: int) -> tuple[int, float] | None:
    """(process group, CPU seconds used: utime + stime) of ``pid``; None if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    # After the command's ")": state is field 3, pgrp 5, utime 14, stime 15 (proc(5)).
    return int(fields[2]), (int(fields[11]) + int(fields[12])) / _CLK_TCK


def _group_cpu_s(pgid: int) -> dict[int, float]:
    """CPU seconds of every live process of the process group ``pgid``, by pid."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _proc_stat(int(entry.name))
            if stat is not None and stat[0] == pgid:
                out[int(entry.name)] = stat[1]
    return out


def _machine() -> tuple[int, int, int]:
    """(busy, steal, all) jiffies of the whole machine so far (``/proc/stat``'s first line)."""
    with open("/proc/stat") as f:
        user, nice, system, idle, iowait, irq, softirq, steal = (int(x) for x in f.readline().split()[1:9])
    return user + nice + system + irq + softirq, steal, user + nice + system + idle + iowait + irq + softirq + steal


class _CpuProbe:
    """CPU seconds of the demo's processes and of this one, read at a moment.

    Parameters
    ----------
    pids : dict
        The demo's ``pids.json``: per site its backend's and router's pid (each
        the leader of its own process group).
    """

    def __init__(self, pids: dict):
        self.pids = pids

    def read(self) -> dict:
        """A snapshot: ``{"t": monotonic, "<site>_web": s, "<site>_group": {pid: s}, "routers": s, "bench": s, "machine": (...)}``."""
        snap: dict = {"t": time.monotonic(), "machine": _machine()}
        for site, p in self.pids["sites"].items():
            group = _group_cpu_s(p["backend"])
            snap[f"{site}_web"] = group.pop(p["backend"], None)
            snap[f"{site}_group"] = group  # the web process's children: forkserver, worker, recorder, 3-D viewer
        snap["routers"] = sum((_proc_stat(p["router"]) or (0, 0.0))[1] for p in self.pids["sites"].values())
        t = os.times()
        snap["bench"] = t.user + t.system
        return snap

    @staticmethod
    def cores(before: dict, after: dict) -> dict:
        """Cores used between two snapshots, per part, and the machine's busy cores and steal %."""
        dt = max(1e-9, after["t"] - before["t"])
        out = {}
        for key in before:
            if key.endswith("_web"):
                out[key] = None if before[key] is None or after[key] is None else (after[key] - before[key]) / dt
            elif key.endswith("_group"):
                # Processes alive at both reads: one that started or ended meanwhile is left out.
                common = before[key].keys() & after[key].keys()
                out[key] = sum(after[key][p] - before[key][p] for p in common) / dt
        out["routers"] = (after["routers"] - before["routers"]) / dt
        out["bench"] = (after["bench"] - before["bench"]) / dt
        busy = after["machine"][0] - before["machine"][0]
        steal = after["machine"][1] - before["machine"][1]
        total = max(1, after["machine"][2] - before["machine"][2])
        out["machine_busy"] = busy / total * (os.cpu_count() or 1)
        out["steal_percent"] = 100.0 * steal / total
        return out


# -- viewers ------------------------------------------------------------------------------
class _Viewer:
    """One WebSocket viewer's record: arrival times of its telemetry messages."""

    def __init__(self):
        self.arrivals: list[float] = []  # time.monotonic() of each telemetry message
        self.batch_sizes: list[int] = []  # and its samples
        self.messages = 0
        self.error: str | None = None
        self.closed_by_server = False


class _Viewers:
    """WebSocket viewers on an asyncio loop of their own thread, plus a probe of that loop's lag."""

    def __init__(self):
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name="viewers", daemon=True)
        self._thread.start()
        self.lags_s: list[tuple[float, float]] = []  # (when, how late a 10 ms sleep woke)
        self._tasks: list = []
        asyncio.run_coroutine_threadsafe(self._lag_probe(), self.loop)

    async def _lag_probe(self) -> None:
        while True:
            asked = time.monotonic()
            await asyncio.sleep(0.01)
            now = time.monotonic()
            self.lags_s.append((now, now - asked - 0.01))

    async def _view(self, url: str, cookie: str, viewer: _Viewer) -> None:
        try:
            async with websockets.connect(url, max_size=None, open_timeout=60,
                                          additional_headers={"Cookie": cookie}) as ws:
                async for raw in ws:
                    now = time.monotonic()
                    viewer.messages += 1
                    message = json.loads(raw)
                    if message["type"] == "telemetry":
                        viewer.arrivals.append(now)
                        viewer.batch_sizes.append(len(message["samples"]["t_s"]))
                viewer.closed_by_server = True
        except asyncio.CancelledError:
            raise
        except (OSError, asyncio.TimeoutError, websockets.WebSocketException) as exc:
            viewer.error = f"{type(exc).__name__}: {exc}"[:200]

    @staticmethod
    async def _cancel_the_rest() -> None:
        tasks = asyncio.all_tasks() - {asyncio.current_task()}
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    def open(self, base_url: str, cookie: str, session_id: str, n: int) -> list[_Viewer]:
        """Start ``n`` viewers of ``session_id`` on ``base_url`` (http://...) with the user's ``cookie``."""
        url = base_url.replace("http", "ws", 1) + f"/api/sessions/{session_id}/stream"
        viewers = [_Viewer() for _ in range(n)]
        for viewer in viewers:
            self._tasks.append(asyncio.run_coroutine_threadsafe(self._view(url, cookie, viewer), self.loop))
        return viewers

    def close_all(self, timeout_s: float = 10.0) -> None:
        """Close every open viewer (cancelling its task closes its WebSocket)."""
        for task in self._tasks:
            task.cancel()
        deadline = time.monotonic() + timeout_s
        for task in self._tasks:
            try:
                task.result(timeout=max(0.1, deadline - time.monotonic()))
            except (Exception, asyncio.CancelledError, concurrent.futures.CancelledError):  # cancelled, or ended with its error recorded
                pass
        self._tasks.clear()

    def stop(self) -> None:
        self.close_all()
        try:  # what is left (the lag probe, a connection's keepalive) ended before the loop stops
            asyncio.run_coroutine_threadsafe(self._cancel_the_rest(), self.loop).result(timeout=15.0)
        except (Exception, concurrent.futures.CancelledError):
            pass
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout=5)


# -- the demo -----------------------------------------------------------------------------
class _Demo:
    """``rehab deploy demo --dir D`` as a child of its own session, stopped whatever happens.

    Parameters
    ----------
    base : Path
        A new directory; the demo's goes in ``base/demo``, its standard error
        in ``base/demo.stderr``.
    """

    def __init__(self, base: Path):
        self.dir = base / "demo"
        self.stderr_path = base / "demo.stderr"
        self._stderr = open(self.stderr_path, "wb")
        # Its own session: a Ctrl-C at the terminal reaches the bench only, which stops the demo in order.
        self.process = subprocess.Popen([sys.executable, "-m", "backend.cli", "deploy", "demo", "--dir", str(self.dir)],
                                        cwd=ROOT, stdout=subprocess.PIPE, stderr=self._stderr, text=True,
                                        start_new_session=True)

    def info(self, timeout_s: float = START_TIMEOUT_S) -> dict:
        """The demo's JSON line, once everything is up."""
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: lines.put(self.process.stdout.readline()), daemon=True).start()
        try:
            line = lines.get(timeout=timeout_s)
        except queue.Empty:
            raise SystemExit(f"the demo was not up within {timeout_s:.0f} s; see {self.stderr_path}") from None
        if not line:
            raise SystemExit(f"the demo exited ({self.process.poll()}): {self.stderr_path}\n{self._tail()}")
        return json.loads(line)

    def pids(self) -> dict:
        return json.loads((self.dir / "pids.json").read_text())

    def _tail(self) -> str:
        return "\n".join(self.stderr_path.read_text(errors="replace").splitlines()[-20:])

    def stop(self) -> list[str]:
        """SIGTERM the demo (it stops devices, backends, routers, PostgreSQL); force what is left. Returns what was."""
        forced = []
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                forced.append(f"demo {self.process.pid}")
                self.process.kill()
                self.process.wait()
        self._stderr.close()
        try:
            pids = self.pids()
        except (OSError, ValueError):
            return forced
        for pgid in pids.get("process_groups", []):
            try:
                os.killpg(pgid, signal.SIGKILL)
                forced.append(f"process group {pgid}")
            except ProcessLookupError:
                pass
        try:
            pg = int((self.dir / "pg" / "data" / "postmaster.pid").read_text().split("\n", 1)[0])
            # Only the demo's own server: a stale file's pid may be another process by now.
            if str(self.dir).encode() in Path(f"/proc/{pg}/cmdline").read_bytes():
                os.kill(pg, signal.SIGQUIT)  # PostgreSQL's immediate shutdown
                forced.append(f"postgres {pg}")
        except (OSError, ValueError):
            pass
        return forced


# -- the bench ----------------------------------------------------------------------------
def _poisson_upper(count: int, confidence: float = 0.95) -> float:
    """Upper end of the exact (Garwood) two-sided ``confidence`` interval of a Poisson count."""
    from scipy.stats import chi2

    return float(chi2.ppf(1.0 - (1.0 - confidence) / 2.0, 2 * (count + 1)) / 2.0)


def _session(client: httpx.Client, session_id: str) -> dict:
    r = client.get(f"/api/sessions/{session_id}")
    r.raise_for_status()
    return r.json()


def _rates(viewers: list[_Viewer], t0: float, t1: float) -> dict:
    """Updates (and samples) per second of each viewer over [t0, t1], and the longest gap between two updates."""
    dt = t1 - t0
    rates, sample_rates, gaps = [], [], []
    for v in viewers:
        inside = [t for t in v.arrivals if t0 <= t < t1]
        rates.append(len(inside) / dt)
        sample_rates.append(sum(n for t, n in zip(v.arrivals, v.batch_sizes) if t0 <= t < t1) / dt)
        edges = [t0] + inside + [t1]
        gaps.append(max(b - a for a, b in zip(edges, edges[1:])))
    return {
        "updates_per_s_min": round(min(rates), 2),
        "updates_per_s_p50": round(statistics.median(rates), 2),
        "updates_per_s_max": round(max(rates), 2),
        "update_gap_max_ms": round(1e3 * max(gaps), 1),
        "update_gap_p50_of_viewers_max_ms": round(1e3 * statistics.median(gaps), 1),
        "samples_per_s_p50": round(statistics.median(sample_rates), 1),
    }


def _lag(pool: _Viewers, t0: float, t1: float) -> dict:
    lags = sorted(lag for t, lag in list(pool.lags_s) if t0 <= t < t1)
    if not lags:
        return {"p99_ms": None, "max_ms": None}
    return {"p99_ms": round(1e3 * lags[min(len(lags) - 1, int(0.99 * len(lags)))], 2), "max_ms": round(1e3 * lags[-1], 2)}


def run(*, phase_s: float, viewers: int, device: str, keep_dir: bool = False, log=print) -> dict:
    """Run the bench (see the module's text) and return its figures."""
    base = Path(tempfile.mkdtemp(prefix="rehab-viewers-mesh-"))
    base.chmod(0o711)  # as root, PostgreSQL runs as its own user, which must reach the demo's directory
    demo = _Demo(base)
    pool: _Viewers | None = None
    clients: list[httpx.Client] = []
    phases: dict[str, dict] = {}
    ok = False
    try:
        t_up = time.monotonic()
        info = demo.info()
        log(f"demo up in {time.monotonic() - t_up:.0f} s: {info['sites']}")
        password = Path(info["admin_password_file"]).read_text().strip()
        urls = {site: s["backend"] for site, s in info["sites"].items()}

        def client(site: str, username: str, password: str) -> httpx.Client:
            c = httpx.Client(base_url=urls[site], timeout=60.0)
            clients.append(c)
            c.post("/api/auth/login", json={"username": username, "password": password}).raise_for_status()
            return c

        admin = client("a", "admin", password)
        r = admin.post("/api/users", json={"username": THERAPIST[0], "password": THERAPIST[1], "role": "therapist"})
        r.raise_for_status()
        therapist_id = r.json()["id"]
        r = admin.post("/api/patients", json={"name": "Viewers Bench", "birth_date": "1970-05-01", "sex": "female",
                                              "height_m": 1.70, "mass_kg": 65.0})
        r.raise_for_status()
        patient_id = r.json()["id"]
        admin.put(f"/api/patients/{patient_id}/assignments",
                  json={"therapist_ids": [therapist_id], "viewer_ids": []}).raise_for_status()
        # The therapist, signed in on both backends: the viewers are theirs (the stream's access check is the real one).
        therapist = {site: client(site, *THERAPIST) for site in urls}
        cookies = {site: "; ".join(f"{k}={v}" for k, v in c.cookies.items()) for site, c in therapist.items()}
        a = therapist["a"]
        r = a.post("/api/sessions", json={"patient_id": patient_id, **SESSION_BODIES[device]})
        if r.status_code != 201:
            raise SystemExit(f"session start refused: {r.status_code} {r.text[:300]}")
        session_id = r.json()["id"]
        deadline = time.monotonic() + 60.0
        while (s := _session(a, session_id))["state"] != "running":
            if s["state"] != "starting" or time.monotonic() > deadline:
                raise SystemExit(f"session not running: {s['state']} {s.get('stop_reason')}")
            time.sleep(0.2)
        period_s = s["period_s"]
        log(f"session {session_id} on a/{device}, period {period_s * 1e3:.1f} ms; warming up")
        time.sleep(5.0)  # past the start-up (and the first cable session's 3-D viewer process start)

        probe = _CpuProbe(demo.pids())
        pool = _Viewers()
        steal0 = _machine()

        def measure(name: str, watchers: list[_Viewer] | None) -> dict:
            s0, c0 = _session(a, session_id), probe.read()
            time.sleep(phase_s)
            s1, c1 = _session(a, session_id), probe.read()
            frames = s1["stats"]["frames"] - s0["stats"]["frames"]
            missed = s1["stats"]["missed_deadlines"] - s0["stats"]["missed_deadlines"]
            p99 = s1["stats"].get("period_error_p99_s")
            out = {
                "duration_s": round(c1["t"] - c0["t"], 2),
                "state_after": s1["state"],
                "frames": frames,
                "missed_deadlines": missed,
                "missed_per_1000_frames": round(1e3 * missed / max(1, frames), 3),
                "period_error_p99_ms_cumulative": round(1e3 * p99, 3) if p99 is not None else None,
                "cores": {k: round(v, 4) if v is not None else None for k, v in _CpuProbe.cores(c0, c1).items()},
                "viewer_loop_lag": _lag(pool, c0["t"], c1["t"]),
            }
            if watchers is not None:
                out.update(_rates(watchers, c0["t"], c1["t"]))
            log(f"{name}: {json.dumps(out)}")
            return out

        phases["baseline"] = measure("baseline", None)
        for name, site in (("mesh", "b"), ("local", "a")):
            s_ramp, t_ramp = _session(a, session_id), time.monotonic()
            watchers = pool.open(urls[site], cookies[site], session_id, viewers)
            deadline = time.monotonic() + 90.0
            while not all(v.arrivals or v.error or v.closed_by_server for v in watchers):
                if time.monotonic() > deadline:
                    break
                time.sleep(0.1)
            ramp_s = time.monotonic() - t_ramp
            time.sleep(1.0)  # the last connections' handshakes and audit inserts settle
            s_ready = _session(a, session_id)
            phase = measure(name, watchers)
            pool.close_all()
            phase["watched_backend"] = site
            phase["viewers"] = viewers
            phase["viewers_connected"] = sum(1 for v in watchers if v.arrivals)
            phase["viewer_errors"] = [v.error for v in watchers if v.error][:5]
            phase["viewers_closed_by_server"] = sum(1 for v in watchers if v.closed_by_server)
            phase["ramp"] = {
                "all_first_update_s": round(ramp_s, 2),
                "missed_deadlines": s_ready["stats"]["missed_deadlines"] - s_ramp["stats"]["missed_deadlines"],
                "frames": s_ready["stats"]["frames"] - s_ramp["stats"]["frames"],
            }
            phases[name] = phase
            time.sleep(2.0)  # the closes handled before the next phase
        steal1 = _machine()
        final = _session(a, session_id)
        a.post(f"/api/sessions/{session_id}/stop")
        ok = True
    finally:
        # Once cleaning up, a second Ctrl-C must not leave the demo half stopped.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if pool is not None:
            pool.stop()
        for c in clients:
            c.close()
        forced = demo.stop()
        if forced:
            log(f"had to force: {forced}")
        if ok and not keep_dir:
            shutil.rmtree(base, ignore_errors=True)
        else:
            log(f"the demo's directory and logs stay in {base}")
        signal.signal(signal.SIGINT, signal.default_int_handler)

    base_phase = phases["baseline"]
    # The misses a viewer phase may have and still be "not above the baseline".
    upper = _poisson_upper(base_phase["missed_deadlines"])
    for name in ("mesh", "local"):
        p = phases[name]
        p["missed_allowed"] = round(upper * p["frames"] / max(1, base_phase["frames"]), 2)
        p["missed_not_above_baseline"] = p["missed_deadlines"] <= p["missed_allowed"]
        watched = p["watched_backend"]
        web = p["cores"][f"{watched}_web"] - base_phase["cores"][f"{watched}_web"]
        backends = sum(p["cores"][f"{s}_{part}"] - base_phase["cores"][f"{s}_{part}"]
                       for s in ("a", "b") for part in ("web", "group"))
        p["cpu_per_viewer_percent_of_core"] = {
            "watched_web_process": round(100.0 * web / viewers, 3),
            "both_backends_all_processes": round(100.0 * backends / viewers, 3),
        }
    steal_share = (steal1[1] - steal0[1]) / max(1, steal1[2] - steal0[2])
    result = {
        "benchmark": "viewers_mesh",
        "when_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
        "cpu_steal_percent": round(100.0 * steal_share, 2),
        "device": device,
        "period_ms": round(period_s * 1e3, 3),
        "phase_s": phase_s,
        "viewers": viewers,
        "viewer_clients": "asyncio websockets clients on one event loop thread of the bench process",
        "session_final_state": final["state"],
        "session_stop_reason": final.get("stop_reason"),
        "missed_rule": "a viewer phase's missed deadlines <= the upper end of the baseline count's exact 95 % "
                       "Poisson interval, times the phase's frames / the baseline's frames",
        "phases": phases,
        "targets": {"session_faulted": False, "missed_not_above_baseline": True,
                    "updates_per_s_min": MIN_UPDATES_PER_S, "viewers_connected": viewers},
    }
    result["meets_targets"] = (
        all(p["state_after"] == "running" for p in phases.values())
        and all(phases[n]["missed_not_above_baseline"] for n in ("mesh", "local"))
        and all(phases[n]["updates_per_s_min"] >= MIN_UPDATES_PER_S for n in ("mesh", "local"))
        and all(phases[n]["viewers_connected"] == viewers for n in ("mesh", "local"))
    )
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--phase-s", type=float, default=30.0, help="length of each phase [30]")
    parser.add_argument("--viewers", type=int, default=50, help="WebSocket viewers in each viewer phase [50]")
    parser.add_argument("--device", choices=sorted(SESSION_BODIES), default="cable-1",
                        help="site a's device the session runs on (both have a 10 ms period) [cable-1]")
    parser.add_argument("--keep-dir", action="store_true", help="keep the demo's directory (its logs) after a good run")
    parser.add_argument("--out", type=Path, default=RESULTS / "viewers_mesh.json")
    args = parser.parse_args(argv)
    # Killed (SIGTERM), still stop the demo and everything it started.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    result = run(phase_s=args.phase_s, viewers=args.viewers, device=args.device, keep_dir=args.keep_dir)
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
