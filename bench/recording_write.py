"""What recording a session costs per control period: JSON + raw channels against raw only.

    python -m bench.recording_write [--frames 100000] [--no-fsync]

One "frame" is one control period as the session worker records it: a
pneumatic state frame and the command answering it (four MCAP messages with
the JSON channels, two without).  Prints, best of three runs of each in the
same process: periods per second the writer sustains when called directly,
microseconds per period, bytes per period, the ratio to the raw-only baseline;
then, through a :class:`RecorderThread`, the caller's cost of ``submit`` while
flooding it and the rate the thread drains; and, for a thread paced at 1 kHz
standing in for the loop, how late it wakes without and with a recorder
thread in the process, at the default 5 ms and at a 0.2 ms switch interval.  Nothing is written to bench/results
(a run on a laptop says little about the rig's PC); the numbers are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

from backend.recording.writer import RecorderThread, SessionRecorder
from hardware.protocol.frames import CommandFrame, StateFlags, StateFrame, encode
from hardware.protocol.schemas import PNEUMATIC_COMMAND, PNEUMATIC_STATE

PERIOD_NS = 1_000_000


def _frames(n: int) -> list[tuple[StateFrame, bytes, CommandFrame, bytes]]:
    # Made before timing: the worker has its frames and bytes already.
    t0 = time.time_ns()
    out = []
    for i in range(n):
        x = 0.05 * (i % 2000) / 2000.0 - 0.025 + 1e-7 * (i % 13)  # varied digits, like sensor data
        s = StateFrame(i + 1, t0 + i * PERIOD_NS, StateFlags.COMMAND_ACTIVE, i, (x, 0.01 + x, 12.5 + x * 100, 3.4e5 + i % 997, 3.5e5 - i % 991, 120.0 + x))
        c = CommandFrame(i + 1, t0 + i * PERIOD_NS + 150_000, 0xDEADBEEF, i + 1, 0, (118.0 + x * 3, x + 1e-3))
        out.append((s, encode(s), c, encode(c)))
    return out


def _recorder(directory: str, name: str, *, write_json: bool, fsync: bool) -> SessionRecorder:
    return SessionRecorder(
        os.path.join(directory, name),
        session_id="bench",
        device_id="rig-1",
        device_kind="pneumatic",
        state_channels=PNEUMATIC_STATE,
        command_channels=PNEUMATIC_COMMAND,
        metadata={"bench": True},
        write_json=write_json,
        fsync=fsync,
    )


def _direct(frames, directory: str, name: str, *, write_json: bool, fsync: bool) -> tuple[float, int]:
    rec = _recorder(directory, name, write_json=write_json, fsync=fsync)
    t0 = time.perf_counter()
    for s, s_raw, c, c_raw in frames:
        rec.state(s, s_raw, s.t_ns + 50_000)
        rec.command(c, c_raw, c.t_ns)
    rec.close()
    elapsed = time.perf_counter() - t0
    size = os.path.getsize(rec.path)
    os.remove(rec.path)
    return elapsed, size


def _threaded(frames, directory: str, *, fsync: bool) -> tuple[float, float]:
    """Caller-side cost of submit, and the time for the thread to write it all."""
    thread = RecorderThread(_recorder(directory, "threaded.mcap", write_json=True, fsync=fsync))
    submit = thread.submit
    t0 = time.perf_counter()
    for s, s_raw, c, c_raw in frames:
        submit("state", s, s_raw, s.t_ns + 50_000)
        submit("command", c, c_raw, c.t_ns)
    t_submit = time.perf_counter() - t0
    thread.stop(timeout=600)
    t_all = time.perf_counter() - t0
    if thread.errors:
        raise RuntimeError(thread.last_error)
    os.remove(thread.recorder.path)
    return t_submit, t_all


def _paced(frames, directory: str, *, record: bool, switch_interval_s: float, fsync: bool) -> dict:
    """A 1 kHz stand-in for the loop thread: how late it wakes, and what submit costs it.

    The thread sleeps until each period (releasing the GIL, as the loop does
    in its Zenoh ``recv``), then needs the GIL back; while the recorder thread
    holds it (a chunk being finished is ~0.5 ms of Python), the wake-up is
    late by up to the interpreter's switch interval.
    """
    previous = sys.getswitchinterval()
    sys.setswitchinterval(switch_interval_s)
    thread = RecorderThread(_recorder(directory, "paced.mcap", write_json=True, fsync=fsync)) if record else None
    late_s, submit_s = [], []
    period_s = PERIOD_NS * 1e-9
    clock = time.perf_counter
    try:
        next_t = clock() + period_s
        for s, s_raw, c, c_raw in frames:
            delay = next_t - clock()
            if delay > 0:
                time.sleep(delay)
            late_s.append(clock() - next_t)
            if thread is not None:
                t0 = clock()
                thread.submit("state", s, s_raw, time.time_ns())
                thread.submit("command", c, c_raw, time.time_ns())
                submit_s.append(clock() - t0)
            next_t += period_s
    finally:
        if thread is not None:
            thread.stop(timeout=60)
            os.remove(thread.recorder.path)
        sys.setswitchinterval(previous)
    late_us = np.asarray(late_s) * 1e6
    out = {
        "wake_late_p50_us": round(float(np.percentile(late_us, 50)), 1),
        "wake_late_p99_us": round(float(np.percentile(late_us, 99)), 1),
        "wake_late_max_us": round(float(late_us.max()), 1),
    }
    if submit_s:
        sub_us = np.asarray(submit_s) * 1e6 / 2
        out["submit_p50_us"] = round(float(np.percentile(sub_us, 50)), 2)
        out["submit_p99_us"] = round(float(np.percentile(sub_us, 99)), 2)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100_000, help="control periods per run")
    parser.add_argument("--paced-s", type=float, default=3.0, help="seconds of each paced 1 kHz run")
    parser.add_argument("--no-fsync", action="store_true", help="flush without fsync")
    args = parser.parse_args(argv)
    fsync = not args.no_fsync
    frames = _frames(args.frames)
    n = len(frames)
    with tempfile.TemporaryDirectory() as directory:
        best_json = best_raw = float("inf")
        size_json = size_raw = 0
        for run in range(3):  # alternate, so both see the same machine state
            t, size_json = _direct(frames, directory, f"json{run}.mcap", write_json=True, fsync=fsync)
            best_json = min(best_json, t)
            t, size_raw = _direct(frames, directory, f"raw{run}.mcap", write_json=False, fsync=fsync)
            best_raw = min(best_raw, t)
        t_submit, t_thread = _threaded(frames, directory, fsync=fsync)
        paced = frames[: int(args.paced_s * 1000)]
        loop = {
            "no_recorder_switch_5ms": _paced(paced, directory, record=False, switch_interval_s=0.005, fsync=fsync),
            "recorder_switch_5ms": _paced(paced, directory, record=True, switch_interval_s=0.005, fsync=fsync),
            "recorder_switch_0.2ms": _paced(paced, directory, record=True, switch_interval_s=0.0002, fsync=fsync),
        }
    result = {
        "benchmark": "recording_write",
        "periods": n,
        "fsync": fsync,
        "json_and_raw_periods_per_s": round(n / best_json),
        "json_and_raw_us_per_period": round(best_json / n * 1e6, 2),
        "raw_only_periods_per_s": round(n / best_raw),
        "raw_only_us_per_period": round(best_raw / n * 1e6, 2),
        "cost_ratio_json_and_raw_to_raw_only": round(best_json / best_raw, 2),
        "bytes_per_period_json_and_raw": round(size_json / n, 1),
        "bytes_per_period_raw_only": round(size_raw / n, 1),
        "submit_us_per_call_flooding": round(t_submit / (2 * n) * 1e6, 3),
        "recorder_thread_periods_per_s": round(n / t_thread),
        "cpu_share_at_1kHz_json_and_raw": round(best_json / n * 1000, 4),
        "paced_1kHz_loop": loop,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
