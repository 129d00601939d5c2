"""A clinic's day on one server: many sessions at once, rotating, with viewers and CPU hogs.

Runs the backend and one device process per device (as ``rehab run`` does),
starts ``--per-kind`` sessions on each device kind, attaches ``--viewers``
WebSocket viewers to each, and every ``--rotate-s`` stops the oldest session
and starts a new one on its device, while ``--hogs`` CPU-bound processes run
at normal priority. It prints, per device kind and overall:

* faulted sessions (target 0) and their reasons;
* missed deadlines as a share of the frames (target < 0.1 %);
* the period error's p99 as a share of the device's period (target < 10 %),
  the worst session's and the median session's;
* deadlines that running sessions missed while another session was starting
  (target 0), and the longest gap between two commands seen by any device;
* the running sessions' misses per session-minute inside start windows and
  inside stop windows against outside them: a start (or a stop) that costs
  deadlines shows as a higher rate inside; and what the misses were: commands
  the worker sent after their window (late), state frames that never came
  (lost), or came too old for the worker (stale);
* the machine's CPU steal over the run (from ``/proc/stat``), beside the figures;
* the machine's own floor on each CPU over the run (:mod:`bench.floor_probe`: how
  late a thread above all of ours wakes), which no session's period error beats:
  on these shared VMs it changes by the minute, and steal does not always show it;
* per session (``sessions``): its life on the day's clock, its period error's
  p99, the floor's worst 30 s window while it ran and the most steal of one
  CPU in one such window (the host's slices of running work, which the
  floor's wake-ups miss); and, beside the day's
  figures, the same per kind over the sessions whose whole life met a quiet
  floor (``on_a_quiet_floor``, window p99 under :data:`QUIET_FLOOR_P99_MS`):
  they tell our loops' share from the host's. ``meets_targets`` judges the
  whole day, whatever the host did.

    python -m bench.clinic_soak [--duration-s 600] [--per-kind 2] [--viewers 2] [--rotate-s 15] [--hogs 2]
                                [--spare-workers 1] [--spare-recorders 1] [--logs DIR]

The results go to ``bench/results/clinic_soak.json`` (``--out`` to choose).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import httpx
import websockets

from bench import write_result
from bench.session_loop import BENCH_PASSWORD, create_therapist
from hardware.node.cli import placement_args
from hardware.realtime import allowed_cpus

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
KINDS = (("pneumatic", "rig"), ("knee_exo", "exo"), ("cable", "cable"))


def _free_port() -> int:
    from tests.conftest import free_port

    return free_port()


def _steal() -> tuple[int, int]:
    """(steal jiffies, all jiffies) of the whole machine so far."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    return fields[7], sum(fields)


def _start_floor_probes(folder: Path) -> list[tuple[subprocess.Popen, Path]]:
    """One :mod:`bench.floor_probe` per CPU, until :func:`_stop_floor_probes`."""
    probes = []
    for cpu in allowed_cpus():
        out = folder / f"floor-cpu{cpu}.json"
        cmd = [sys.executable, "-m", "bench.floor_probe", "--cpu", str(cpu), "--out", str(out)]
        probes.append((subprocess.Popen(cmd, cwd=ROOT), out))
    return probes


def _stop_floor_probes(probes: list[tuple[subprocess.Popen, Path]]) -> list[dict]:
    """Stop the probes; their figures, one dict per CPU (``error`` where a probe gave none)."""
    for proc, _ in probes:
        proc.terminate()
    floor = []
    for proc, out in probes:
        try:
            proc.wait(timeout=10)
            floor.append(json.loads(out.read_text()))
        except (subprocess.TimeoutExpired, OSError, ValueError) as exc:
            proc.kill()
            floor.append({"error": f"{type(exc).__name__}: {exc}"})
    return floor


def session_body(kind: str, device_id: str, patient_id: int) -> dict:
    """A session of each kind with the seeds' nominal settings."""
    if kind == "pneumatic":
        return {
            "patient_id": patient_id, "device_id": device_id, "mode": "active-assisted",
            "gains": {"K_ad_N_per_m": 15000.0, "C_ad_N_s_per_m": 15.0, "M_ad_kg": 0.0},
            "trajectory": {"kind": "sine", "amplitude_m": 0.02, "frequency_hz": 0.5},
        }
    if kind == "knee_exo":
        return {"patient_id": patient_id, "device_id": device_id, "mode": "active-assisted"}
    return {"patient_id": patient_id, "device_id": device_id, "mode": "active-resistive"}


class _Viewers:
    """WebSocket viewers on an event loop of their own thread; counts samples per session."""

    def __init__(self, base_ws: str, cookie: str):
        self.base_ws, self.cookie = base_ws, cookie
        self.samples: dict[str, int] = {}
        self.errors = 0
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self._thread.start()

    async def _view(self, session_id: str) -> None:
        url = f"{self.base_ws}/api/sessions/{session_id}/stream"
        try:
            async with websockets.connect(url, max_size=None, additional_headers={"Cookie": self.cookie}) as ws:
                async for raw in ws:
                    message = json.loads(raw)
                    if message["type"] == "telemetry":
                        self.samples[session_id] = self.samples.get(session_id, 0) + len(message["samples"]["t_s"])
                    elif message["type"] == "session" and message["session"]["state"] not in ("starting", "running"):
                        return
        except (OSError, websockets.WebSocketException):
            self.errors += 1

    def watch(self, session_id: str, n: int) -> None:
        for _ in range(n):
            asyncio.run_coroutine_threadsafe(self._view(session_id), self.loop)

    def close(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout=5)


def _device_statuses(endpoint: str, site: str, device_ids: list[str]) -> dict[str, dict]:
    import zenoh

    from hardware.protocol import keys
    from hardware.zenoh_config import make_config

    out = {}
    session = zenoh.open(make_config(mode="client", connect=[endpoint]))
    try:
        for device_id in device_ids:
            for reply in session.get(keys.device_key(site, device_id, "info"), timeout=3.0):
                if reply.ok is not None:
                    out[device_id] = json.loads(reply.ok.payload.to_bytes())["status"]
    finally:
        session.close()
    return out


#: A worker reports its counters every 0.25 s (backend.session.worker.STATUS_INTERVAL_S): a
#: window's "after" is read this long after its action, so that misses of the action's last
#: moments are not counted in the next window (the window's exposure includes the wait).
STATUS_CATCH_UP_S = 0.3


def _missed(client: httpx.Client, session_ids: list[str]) -> dict[str, dict[str, int]]:
    """Per running session: its missed deadlines, of which commands sent late, state frames lost,
    and state frames its worker rejected, by reason."""
    out = {}
    for sid in session_ids:
        r = client.get(f"/api/sessions/{sid}")
        if r.status_code == 200 and r.json()["state"] == "running":
            stats = r.json()["stats"]
            rejected = {k: int(v) for k, v in (stats.get("rejected") or {}).items() if k not in ("accepted", "gap")}
            out[sid] = {"missed": stats["missed_deadlines"], "late": int(stats.get("late_commands", 0)),
                        "lost": _lost_frames(stats), **rejected}
    return out


def _lost_frames(stats: dict) -> int:
    """State frames that never reached the worker: the gaps between accepted frames, less the
    frames that came and were rejected (a reordered one opens no gap)."""
    rejected = stats.get("rejected") or {}
    return int(rejected.get("gap", 0)) - sum(int(rejected.get(k, 0)) for k in ("decode", "nan", "range", "stale"))


def _window_misses(before: dict, after: dict) -> dict[str, dict[str, int]]:
    """Misses between two :func:`_missed` reads, per session that missed any: ``missed``, and of
    them ``late`` (the command went out after its window), ``lost`` (the state never came) and
    the rejected state frames by reason (``stale``: came older than the worker takes)."""
    out = {}
    for sid, b in before.items():
        a = after.get(sid)
        if a is not None and a["missed"] > b["missed"]:
            out[sid] = {k: a[k] - b.get(k, 0) for k in a if k == "missed" or a[k] > b.get(k, 0)}
    return out


def _by_cause(windows: list[dict]) -> dict[str, int]:
    """The windows' misses summed by cause (``late``, ``lost``, ``stale``, ...)."""
    total: dict[str, int] = {}
    for window in windows:
        for misses in window["misses"].values():
            for cause, n in misses.items():
                if cause != "missed":
                    total[cause] = total.get(cause, 0) + n
    return total


@dataclass
class _Windows:
    """The running sessions' misses inside one kind of window: every start, or every stop."""

    misses: int = 0
    exposure_s: float = 0.0  # session-seconds of running sessions inside the windows
    detail: list[dict] = field(default_factory=list)

    def measure(self, client: httpx.Client, running: list[str], action, *, label: dict, t0: float):
        """Run ``action()`` as one window over the ``running`` sessions; return what it returned.

        The window lasts from the action to :data:`STATUS_CATCH_UP_S` after it, so
        that the workers' reports of its misses have come in.
        """
        before = _missed(client, running)
        window_start = time.monotonic()
        result = action()
        time.sleep(STATUS_CATCH_UP_S)
        after = _missed(client, running)
        # The misses in these session-seconds are set against the same sessions' rate
        # outside any start or stop.
        self.exposure_s += (time.monotonic() - window_start) * len(running)
        missed = _window_misses(before, after)
        if missed:
            self.misses += sum(m["missed"] for m in missed.values())
            self.detail.append({**label, "t_s": round(time.monotonic() - t0, 1), "misses": missed})
        return result


#: A floor window is quiet when its p99 is under this [ms]: a tenth of the period error
#: target of a 10 ms loop (1 ms) with room for the hops of a frame (device, Zenoh, worker),
#: each of which meets the floor. Quiet hours here measure 0.06-0.2 ms; a busy host 0.5-8 ms.
QUIET_FLOOR_P99_MS = 0.3


def _floor_during(floor: list[dict], from_s: float, to_s: float, figure: str = "window_p99_ms") -> float | None:
    """The highest window p99 [ms] (or other per-window ``figure``, such as
    ``window_steal_ms``), over every CPU, of the floor windows that overlap
    [``from_s``, ``to_s``] (monotonic clock); None if none does."""
    worst = None
    for cpu in floor:
        origin, width = cpu.get("windows_from_monotonic_s"), cpu.get("window_s")
        if origin is None or not width:
            continue
        for i, value in enumerate(cpu.get(figure, [])):
            lo = origin + i * width
            if lo < to_s and lo + width > from_s:
                worst = value if worst is None else max(worst, value)
    return worst


def _session_figures(session: dict, read: dict, floor: list[dict], day_start: float) -> dict:
    """One session's line of the results: its life on the day's clock, its period error's p99
    and the machine's floor while it ran (the worst 30 s window's p99 on any CPU, and the
    most CPU time the host took from one CPU in one window: steal shows the stalls of
    running work that the floor's wake-ups miss)."""
    p99_s = read["stats"].get("period_error_p99_s")
    return {
        "device_id": session["device_id"],
        "kind": session["kind"],
        "from_s": round(session["from"] - day_start, 1),  # the day's first sessions start before it
        "to_s": round(session["to"] - day_start, 1),
        "state": read["state"],
        "period_error_p99_percent_of_period": None if p99_s is None else round(100.0 * p99_s / read["period_s"], 2),
        "floor_p99_ms_worst_window": _floor_during(floor, session["from"], session["to"]),
        "steal_ms_worst_window": _floor_during(floor, session["from"], session["to"], "window_steal_ms"),
    }


def _on_a_quiet_floor(sessions: list[dict]) -> dict:
    """The period error's p99 of the sessions whose every floor window was quiet, per kind:
    what our loops do when the host lets them (beside the whole day's figures, not for them)."""
    quiet = [s for s in sessions if s["floor_p99_ms_worst_window"] is not None
             and s["floor_p99_ms_worst_window"] < QUIET_FLOOR_P99_MS and s["period_error_p99_percent_of_period"] is not None]
    per_kind = {}
    for kind, _ in KINDS:
        p99s = [s["period_error_p99_percent_of_period"] for s in quiet if s["kind"] == kind]
        if p99s:
            per_kind[kind] = {"sessions": len(p99s), "period_error_p99_worst_percent_of_period": max(p99s),
                              "period_error_p99_median_percent_of_period": round(statistics.median(p99s), 2)}
    return {"floor_p99_under_ms": QUIET_FLOOR_P99_MS, "sessions": len(quiet), "of": len(sessions), "per_kind": per_kind}


def run(*, duration_s: float, per_kind: int, viewers: int, rotate_s: float, hogs: int, logs: Path | None = None,
        spare_workers: int = 1, spare_recorders: int = 1, log=print) -> dict:
    """Run the soak and return its figures (see the module's text)."""
    site = f"soak{os.getpid()}"
    http_port, zenoh_port = _free_port(), _free_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    data_dir = Path(tempfile.mkdtemp(prefix="rehab-soak-"))
    # The 3-D viewer (started by the first cable session) on a port of its own, not a `make run`'s 8081.
    env = dict(os.environ, REHAB_SITE=site, REHAB_ZENOH_LISTEN=endpoint, REHAB_DATA_DIR=str(data_dir),
               REHAB_VISER_PORT=str(_free_port()), REHAB_SPARE_WORKERS=str(spare_workers),
               REHAB_SPARE_RECORDERS=str(spare_recorders))
    if logs is not None:
        logs.mkdir(parents=True, exist_ok=True)

    def output(name: str) -> dict:
        # Each process's log to a file of its own with --logs, otherwise nowhere.
        err = open(logs / f"{name}.log", "wb") if logs is not None else subprocess.DEVNULL
        return {"stdout": err, "stderr": err, "cwd": ROOT, "env": env}

    procs = [subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port", str(http_port)], **output("backend"))]
    devices = [(kind, f"{prefix}-{i + 1}") for i in range(per_kind) for kind, prefix in KINDS]
    # Spread over the CPUs and apart in phase on each, as `rehab run` does.
    for (kind, device_id), placement in zip(devices, placement_args(devices)):
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "hardware.node", "--kind", kind, "--id", device_id, "--site", site, "--connect", endpoint,
             *placement],
            **output(f"device-{device_id}"),
        ))
    hog_procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(hogs)]
    client = httpx.Client(base_url=f"http://127.0.0.1:{http_port}", timeout=60)
    viewer_pool = None
    sessions: list[dict] = []  # {"id", "kind", "device_id", "live"}
    starts, stops = _Windows(), _Windows()
    start_durations_s: list[float] = []  # POST /api/sessions, request to answer
    refused: list[str] = []
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if client.get("/api/health").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                raise SystemExit("backend did not answer within 60 s")
            time.sleep(0.2)
        create_therapist(f"sqlite:///{data_dir / 'rehab.db'}")
        client.post("/api/auth/login", json={"username": "bench", "password": BENCH_PASSWORD}).raise_for_status()
        patient = client.post(
            "/api/patients", json={"name": "Soak", "birth_date": "1970-01-01", "sex": "other", "height_m": 1.7, "mass_kg": 70}
        )
        patient.raise_for_status()
        patient_id = patient.json()["id"]
        while True:
            online = {d["id"] for d in client.get("/api/devices").json() if d["online"] and d["kind"]}
            if all(device_id in online for _, device_id in devices):
                break
            if time.monotonic() > deadline:
                raise SystemExit(f"devices not online within 60 s: {sorted(set(d for _, d in devices) - online)}")
            time.sleep(0.2)
        cookie = "; ".join(f"{k}={v}" for k, v in client.cookies.items())
        viewer_pool = _Viewers(f"ws://127.0.0.1:{http_port}", cookie)
        t0 = time.monotonic()

        def stop(session: dict) -> None:
            # A stop's window, as a start's (below): the running sessions' misses while one ends.
            running = [s["id"] for s in sessions if s.get("live") and s is not session]
            stops.measure(client, running, lambda: client.post(f"/api/sessions/{session['id']}/stop"),
                          label={"stopping": session["device_id"]}, t0=t0)
            session["live"], session["to"] = False, time.monotonic()

        def post_start(kind: str, device_id: str) -> httpx.Response:
            sent = time.monotonic()
            r = client.post("/api/sessions", json=session_body(kind, device_id, patient_id))
            start_durations_s.append(time.monotonic() - sent)
            return r

        def start(kind: str, device_id: str) -> None:
            running = [s["id"] for s in sessions if s.get("live")]
            r = starts.measure(client, running, lambda: post_start(kind, device_id), label={"starting": device_id}, t0=t0)
            if r.status_code != 201:
                refused.append(f"{device_id}: {r.status_code} {r.text[:200]}")
                log(f"{time.monotonic() - t0:7.1f} s  start on {device_id} refused: {r.status_code} {r.text[:200]}")
                return
            s = r.json()
            sessions.append({"id": s["id"], "kind": kind, "device_id": device_id, "live": True, "from": time.monotonic()})
            viewer_pool.watch(s["id"], viewers)
            log(f"{time.monotonic() - t0:7.1f} s  started {kind} session on {device_id}")

        # The floor from before the first start, so that it covers every session's whole life.
        probes = _start_floor_probes(data_dir)
        procs += [proc for proc, _ in probes]  # stopped with the rest if the day fails
        for kind, device_id in devices:
            start(kind, device_id)
        # The day (its duration, the steal) starts once every session runs: on a busy
        # machine the first starts alone can take tens of seconds.
        steal0 = _steal()
        day_start = time.monotonic()
        next_rotation = day_start + rotate_s
        end = day_start + duration_s
        while time.monotonic() < end:
            time.sleep(max(0.0, min(next_rotation, end) - time.monotonic()))
            if time.monotonic() >= end:
                break
            live = [s for s in sessions if s.get("live")]
            if live:
                oldest = live[0]  # sessions are kept in the order they started
                stop(oldest)
                start(oldest["kind"], oldest["device_id"])
            next_rotation += rotate_s
        elapsed_s = time.monotonic() - day_start
        steal1 = _steal()
        for s in sessions:
            s.setdefault("to", time.monotonic())  # still running: the figures are read now
        floor = _stop_floor_probes(probes)
        reads = {s["id"]: client.get(f"/api/sessions/{s['id']}").json() for s in sessions}
        for s in sessions:
            if s.get("live"):
                client.post(f"/api/sessions/{s['id']}/stop")
        device_status = _device_statuses(endpoint, site, [d for _, d in devices])
    finally:
        if viewer_pool is not None:
            viewer_pool.close()
        client.close()
        for p in hog_procs + procs:
            p.terminate()
        for p in hog_procs + procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()

    per_kind_out = {}
    faulted = []
    for kind, _ in KINDS:
        rows = [reads[s["id"]] for s in sessions if s["kind"] == kind]
        if not rows:
            continue
        period_s = rows[0]["period_s"]
        frames = sum(r["stats"]["frames"] for r in rows)
        missed = sum(r["stats"]["missed_deadlines"] for r in rows)
        p99s = [r["stats"]["period_error_p99_s"] for r in rows if r["stats"].get("period_error_p99_s") is not None]
        bad = [f"{r['device_id']}: {r['stop_reason']}" for r in rows if r["state"] == "faulted"]
        faulted += bad
        per_kind_out[kind] = {
            "period_ms": round(period_s * 1e3, 3),
            "sessions": len(rows),
            "faulted": len(bad),
            "frames": frames,
            "missed_deadlines": missed,
            "missed_share_percent": round(100.0 * missed / max(1, frames), 4),
            # Of the missed: commands sent after their window, state frames that never came,
            # and state frames that came older than the worker takes (3 periods).
            "late_commands": sum(int(r["stats"].get("late_commands", 0)) for r in rows),
            "lost_frames": sum(_lost_frames(r["stats"]) for r in rows),
            "stale_frames": sum(int((r["stats"].get("rejected") or {}).get("stale", 0)) for r in rows),
            "period_error_p99_worst_percent_of_period": round(100.0 * max(p99s) / period_s, 2) if p99s else None,
            "period_error_p99_median_percent_of_period": round(100.0 * statistics.median(p99s) / period_s, 2) if p99s else None,
            "command_gap_max_ms": max(
                (round(device_status.get(s["device_id"], {}).get("command_gap_max_s", 0.0) * 1e3, 1)
                 for s in sessions if s["kind"] == kind), default=None),
            "viewer_samples": sum(viewer_pool.samples.get(r["id"], 0) for r in rows) if viewer_pool else 0,
        }
    frames = sum(k["frames"] for k in per_kind_out.values())
    missed = sum(k["missed_deadlines"] for k in per_kind_out.values())
    session_s = sum(k["frames"] * k["period_ms"] / 1e3 for k in per_kind_out.values())
    outside_s = max(1e-9, session_s - starts.exposure_s - stops.exposure_s)
    steal_share = (steal1[0] - steal0[0]) / max(1, steal1[1] - steal0[1])
    result = {
        "benchmark": "clinic_soak",
        "when_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
        "duration_s": round(elapsed_s, 1),
        "concurrent_sessions": len(devices),
        "sessions_run": len(sessions),
        "viewers_per_session": viewers,
        "rotate_every_s": rotate_s,
        "cpu_hogs": hogs,
        "spare_workers": spare_workers,
        "spare_recorders": spare_recorders,
        "cpu_steal_percent": round(100.0 * steal_share, 2),
        # The machine's own floor on each CPU over the day (bench.floor_probe): no loop's
        # period error on a CPU can be lower than that CPU's lateness there.
        "machine_floor": floor,
        "faulted_sessions": len(faulted),
        "faults": faulted,
        "refused_starts": refused,
        "missed_share_percent": round(100.0 * missed / max(1, frames), 4),
        "missed_during_other_starts": starts.misses,
        "missed_during_other_starts_by_cause": _by_cause(starts.detail),
        "missed_during_other_starts_detail": starts.detail,
        # Does a start cost running sessions deadlines? Their miss rate inside start windows
        # against outside them (the machine's own stalls make the second non-zero).
        "start_s": {
            "p50": round(statistics.median(start_durations_s), 2) if start_durations_s else None,
            "max": round(max(start_durations_s), 2) if start_durations_s else None,
        },
        "missed_during_other_stops": stops.misses,
        "missed_during_other_stops_by_cause": _by_cause(stops.detail),
        "missed_during_other_stops_detail": stops.detail,
        "missed_per_session_minute": {
            "during_other_starts": round(60.0 * starts.misses / max(1e-9, starts.exposure_s), 3),
            "during_other_stops": round(60.0 * stops.misses / max(1e-9, stops.exposure_s), 3),
            "otherwise": round(60.0 * (missed - starts.misses - stops.misses) / outside_s, 3),
            "start_window_session_s": round(starts.exposure_s, 1),
            "stop_window_session_s": round(stops.exposure_s, 1),
        },
        "viewer_errors": viewer_pool.errors if viewer_pool else 0,
        "per_kind": per_kind_out,
        "targets": {
            "faulted_sessions": 0, "missed_share_percent": 0.1,
            "period_error_p99_percent_of_period": 10.0, "missed_during_other_starts": 0,
        },
    }
    result["sessions"] = [_session_figures(s, reads[s["id"]], floor, day_start) for s in sessions]
    result["on_a_quiet_floor"] = _on_a_quiet_floor(result["sessions"])
    worst_p99 = max((k["period_error_p99_worst_percent_of_period"] or 0.0) for k in per_kind_out.values())
    result["meets_targets"] = (
        not faulted and not refused and result["missed_share_percent"] < 0.1 and worst_p99 < 10.0 and starts.misses == 0
    )
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration-s", type=float, default=600.0)
    parser.add_argument("--per-kind", type=int, default=2, help="concurrent sessions per device kind [2]")
    parser.add_argument("--viewers", type=int, default=2, help="WebSocket viewers per session [2]")
    parser.add_argument("--rotate-s", type=float, default=15.0, help="stop one session and start another this often [15]")
    parser.add_argument("--hogs", type=int, default=2, help="CPU-bound processes at normal priority [2]")
    parser.add_argument("--spare-workers", type=int, default=1,
                        help="warm session workers kept ready (REHAB_SPARE_WORKERS; 0: a new one per session) [1]")
    parser.add_argument("--spare-recorders", type=int, default=1,
                        help="warm session recorders kept ready (REHAB_SPARE_RECORDERS; 0: a new one per session) [1]")
    parser.add_argument("--out", type=Path, default=RESULTS / "clinic_soak.json")
    parser.add_argument("--logs", type=Path, default=None,
                        help="write the backend's and each device's log to this folder (with RUST_LOG, Zenoh's too)")
    args = parser.parse_args(argv)
    # Killed (SIGTERM), still stop the backend, the devices and the hogs it started.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    result = run(duration_s=args.duration_s, per_kind=args.per_kind, viewers=args.viewers, rotate_s=args.rotate_s,
                 hogs=args.hogs, logs=args.logs, spare_workers=args.spare_workers,
                 spare_recorders=args.spare_recorders)
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
