"""EMG pipeline throughput on 3 x 1 kHz channels, against a per-sample Python filter loop, in one run.

    python -m bench.emg_pipeline

Processes 60 s of simulated 3-channel EMG (the generator of
``hardware/sim/emg.py``: hum, artefacts, noise) through the whole chain
(20-450 Hz band-pass, 50 Hz notch, rectification, 6 Hz envelope, 100 ms
moving RMS, normalisation):

* batch, :func:`backend.emg.pipeline.process` on the whole recording;
* streaming, :class:`backend.emg.pipeline.EmgStream` in 100-sample blocks
  (100 ms of data per push, the live path) and in 10-sample blocks;
* the baseline: the same filters as direct-form-II-transposed biquads and a
  running-sum RMS, stepped per sample in plain Python (timed on 5 s and
  extrapolated), checked against the batch output.

Throughput is reported as the real-time factor (seconds of 3-channel signal
per second of CPU). Writes ``bench/results/emg_pipeline.json``. Target:
streaming in 100-sample blocks at more than 100 times real time.
"""

from __future__ import annotations

import json
import math
import statistics
import time
from pathlib import Path

import numpy as np

from backend.emg.pipeline import EmgPipelineConfig, EmgStream, process
from hardware.sim.emg import EmgConfig, EmgGenerator

RESULTS = Path(__file__).resolve().parent / "results"
FS = 1000.0
DURATION_S = 60.0
BASELINE_S = 5.0
TARGET_X = 100.0
REPEATS = 5


def _python_loop(raw: np.ndarray, cfg: EmgPipelineConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample biquad cascade + envelope + running RMS, in plain Python."""
    pre, env = cfg.filters()
    pre, env = pre.tolist(), env.tolist()
    n_ch, n = raw.shape
    window = cfg.rms_window_samples
    out_env = [[0.0] * n for _ in range(n_ch)]
    out_rms = [[0.0] * n for _ in range(n_ch)]
    for ch in range(n_ch):
        zp = [[0.0, 0.0] for _ in pre]
        ze = [[0.0, 0.0] for _ in env]
        ring = [0.0] * window
        acc = 0.0
        x_ch = raw[ch].tolist()
        for i in range(n):
            x = x_ch[i]
            for s, z in zip(pre, zp):
                y = s[0] * x + z[0]
                z[0] = s[1] * x - s[4] * y + z[1]
                z[1] = s[2] * x - s[5] * y
                x = y
            filtered = x
            sq = filtered * filtered
            acc += sq - ring[i % window]
            ring[i % window] = sq
            out_rms[ch][i] = math.sqrt(max(acc, 0.0) / window)
            x = abs(filtered)
            for s, z in zip(env, ze):
                y = s[0] * x + z[0]
                z[0] = s[1] * x - s[4] * y + z[1]
                z[1] = s[2] * x - s[5] * y
                x = y
            out_env[ch][i] = x
    return np.array(out_env), np.array(out_rms)


def _best(fn, repeats=REPEATS) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> int:
    n = int(DURATION_S * FS)
    gen = EmgGenerator(EmgConfig(seed=1))
    t = np.arange(n) / FS
    activation = np.tile(0.3 + 0.2 * np.sin(2 * np.pi * 0.6 * t), (3, 1))
    raw = gen.generate(activation, 10.0 * np.sin(2 * np.pi * 0.6 * t))
    cfg = EmgPipelineConfig(notch_hz=50.0)
    ref = np.ones(3)

    process(raw[:, :2000], cfg, ref)  # warm-up
    batch_best, batch_med = _best(lambda: process(raw, cfg, ref))

    def stream(block: int):
        s = EmgStream(cfg, reference=ref)
        for i in range(0, n, block):
            s.push(raw[:, i:i + block], first_index=i)

    s100_best, s100_med = _best(lambda: stream(100))
    s10_best, s10_med = _best(lambda: stream(10), repeats=2)

    nb = int(BASELINE_S * FS)
    t0 = time.perf_counter()
    env_loop, rms_loop = _python_loop(raw[:, :nb], cfg)
    loop_s = time.perf_counter() - t0
    loop_x = BASELINE_S / loop_s
    ref_out = process(raw[:, :nb], cfg)
    err = max(float(np.max(np.abs(env_loop - ref_out.envelope))), float(np.max(np.abs(rms_loop - ref_out.rms))))

    xs = {name: DURATION_S / v for name, v in
          (("batch", batch_med), ("stream_100", s100_med), ("stream_10", s10_med))}
    result = {
        "benchmark": "emg_pipeline",
        "signal": {"channels": 3, "fs_hz": FS, "duration_s": DURATION_S},
        "chain": "band-pass 20-450 Hz (4th order), notch 50 Hz, rectify, 6 Hz envelope (2nd order), 100 ms RMS, normalise",
        "batch": {"best_s": round(batch_best, 5), "median_s": round(batch_med, 5), "x_real_time": round(xs["batch"], 1)},
        "stream_100_sample_blocks": {"best_s": round(s100_best, 5), "median_s": round(s100_med, 5),
                                     "x_real_time": round(xs["stream_100"], 1),
                                     "per_block_us": round(s100_med / (n / 100) * 1e6, 1)},
        "stream_10_sample_blocks": {"median_s": round(s10_med, 5), "x_real_time": round(xs["stream_10"], 1)},
        "python_loop_baseline": {"method": "per-sample biquads + running RMS in Python", "timed_s_of_signal": BASELINE_S,
                                 "cpu_s": round(loop_s, 3), "x_real_time": round(loop_x, 2),
                                 "max_abs_diff_vs_batch": err},
        "ratio_stream_100_over_loop": round(xs["stream_100"] / loop_x, 1),
        "ratio_batch_over_loop": round(xs["batch"] / loop_x, 1),
        "target_x_real_time": TARGET_X,
        "meets_target": bool(xs["stream_100"] > TARGET_X),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "emg_pipeline.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"60 s of 3 x 1 kHz EMG: batch {batch_med * 1e3:.1f} ms ({xs['batch']:.0f}x real time)")
    print(f"streaming, 100-sample blocks: {s100_med * 1e3:.1f} ms ({xs['stream_100']:.0f}x real time, "
          f"{result['stream_100_sample_blocks']['per_block_us']:.0f} us per block); 10-sample blocks {xs['stream_10']:.0f}x")
    print(f"per-sample Python loop: {loop_x:.1f}x real time (max |diff| vs batch {err:.1e}); "
          f"streaming is {xs['stream_100'] / loop_x:.0f}x faster")
    print(f"target > {TARGET_X:.0f}x real time: {result['meets_target']}")
    print("wrote", (RESULTS / "emg_pipeline.json").relative_to(RESULTS.parent.parent).as_posix())
    return 0 if result["meets_target"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
