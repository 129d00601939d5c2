"""Encode + decode cost of a state frame: our binary frame against JSON, in one run.

    python -m bench.codec

Prints microseconds per encode+decode (+ validation for ours) and bytes per
frame, and the ratio to the JSON baseline measured in the same run.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from hardware.protocol.frames import StateFlags, StateFrame, decode, encode
from hardware.protocol.schemas import PNEUMATIC_STATE
from hardware.protocol.validate import FrameValidator

RESULTS = Path(__file__).resolve().parent / "results"
N = 100_000


def _per_call_us(fn) -> float:
    best = float("inf")
    for _ in range(5):  # best of five: the least disturbed run
        t0 = time.perf_counter()
        for _ in range(N):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / N * 1e6


def main() -> int:
    frame = StateFrame(123456, time.time_ns(), StateFlags.COMMAND_ACTIVE, 123455, (0.0123, -0.01, 12.5, 3.4e5, 3.5e5, 120.0))
    names = PNEUMATIC_STATE.names

    def binary() -> None:
        decode(encode(frame))

    validator = FrameValidator(PNEUMATIC_STATE, StateFrame, max_age_s=1e9)

    def binary_validated() -> None:
        validator.last_seq = None
        validator.accept(encode(frame))

    def as_json() -> None:
        text = json.dumps(
            {"v": 1, "seq": frame.seq, "t_ns": frame.t_ns, "flags": int(frame.flags),
             "command_seq": frame.command_seq, **dict(zip(names, frame.values))}
        ).encode()
        json.loads(text)

    json_bytes = len(json.dumps({"v": 1, "seq": frame.seq, "t_ns": frame.t_ns, "flags": 8, "command_seq": 1, **dict(zip(names, frame.values))}))
    t_json = _per_call_us(as_json)
    t_bin = _per_call_us(binary)
    t_val = _per_call_us(binary_validated)
    result = {
        "benchmark": "codec",
        "json_encode_decode_us": round(t_json, 3),
        "binary_encode_decode_us": round(t_bin, 3),
        "binary_encode_decode_validate_us": round(t_val, 3),
        "speedup_vs_json": round(t_json / t_bin, 2),
        "bytes_binary": len(encode(frame)),
        "bytes_json": json_bytes,
    }
    print(json.dumps(result, indent=2))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "codec.json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
