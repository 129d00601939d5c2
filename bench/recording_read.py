"""What reading a recording back costs: open + summary, series, CSV, raw frames.

    python -m bench.recording_read [--frames 100000]

Writes a synthetic pneumatic session of ``--frames`` control periods (state +
command, JSON and raw channels, as the worker records them), then times, best
of three: ``open_recording(...).summary()`` (one pass over the file, then
numpy), ``series`` of two channels at 2000 points on the loaded recording,
``to_csv`` of every row, and iterating ``frames("state")``.  Printed per
period, and scaled to a 30-minute 1 kHz session so the web side knows what
to cache.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import tempfile
import time

from backend.recording.reader import open_recording, to_csv
from bench.recording_write import _frames, _recorder

SESSION_30_MIN_PERIODS = 30 * 60 * 1000


def _best(fn, runs: int = 3) -> float:
    best = float("inf")
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100_000, help="control periods in the recording")
    args = parser.parse_args(argv)
    frames = _frames(args.frames)
    n = len(frames)
    with tempfile.TemporaryDirectory() as directory:
        rec = _recorder(directory, "read.mcap", write_json=True, fsync=False)
        for s, s_raw, c, c_raw in frames:
            rec.state(s, s_raw, s.t_ns + 50_000)
            rec.command(c, c_raw, c.t_ns)
        rec.close()
        path = rec.path
        size = os.path.getsize(path)
        t_summary = _best(lambda: open_recording(path).summary())
        loaded = open_recording(path)
        loaded.summary()
        t_series = _best(lambda: loaded.series(["x_m", "x_c_m"], max_points=2000))
        t_csv = _best(lambda: to_csv(loaded, io.StringIO()))
        t_frames = _best(lambda: sum(1 for _ in open_recording(path).frames("state")))

    def per_period_us(t: float) -> float:
        return round(t / n * 1e6, 3)

    def for_30_min_s(t: float) -> float:
        return round(t / n * SESSION_30_MIN_PERIODS, 1)

    result = {
        "benchmark": "recording_read",
        "periods": n,
        "file_bytes": size,
        "open_and_summary_us_per_period": per_period_us(t_summary),
        "series_2000_points_ms": round(t_series * 1e3, 2),
        "to_csv_us_per_row": per_period_us(t_csv),
        "frames_state_us_per_frame": per_period_us(t_frames),
        "open_and_summary_s_for_30_min_at_1kHz": for_30_min_s(t_summary),
        "to_csv_s_for_30_min_at_1kHz": for_30_min_s(t_csv),
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
