"""``bench.records_load``'s machinery in a tiny configuration: one PostgreSQL, 1 then 2
backends behind nginx, two 1 s steps each.

It checks what must hold on any machine: every request of every step answered 200 (one
login through the proxy is good on both backends), both backends served requests, and
the result has the shape the bench writes. The latencies and rates are printed, never
asserted: they are the bench's (``python -m bench.records_load``)."""

from __future__ import annotations

import doctest
import json

from bench import records_load


def test_the_search_bisects_between_the_highest_pass_and_the_lowest_failure():
    assert doctest.testmod(records_load).failed == 0


def test_a_tiny_records_load_runs_one_and_two_backends_behind_the_proxy(tmp_path):
    # A limit no machine reaches: the steps pass unless a request fails (the search then grows, 20 then 40/s).
    result = records_load.run(backends=(1, 2), step_s=1.0, warmup_s=0.5, start_rate=20.0, growth=2.0, max_steps=2,
                              p99_limit_ms=60_000.0, log=print)
    (tmp_path / "records_load.json").write_text(json.dumps(result, indent=2))
    print(json.dumps({k: result[k] for k in ("max_rate_per_s", "ratio_2_to_1", "cpu_steal_percent", "duration_s")}))
    assert [c["backends"] for c in result["configurations"]] == [1, 2]
    for configuration in result["configurations"]:
        steps = configuration["steps"]
        assert len(steps) == 2 and steps[0]["rate_per_s"] == 20.0
        for step in steps:
            assert step["requests"] == int(step["rate_per_s"] * 1.0) and step["errors"] == {}, step
            assert len(step["requests_per_backend"]) == configuration["backends"]
            assert all(n > 0 for n in step["requests_per_backend"]), step  # round-robin
            assert set(step["cpu_ms_per_request"]) == {"backends", "nginx", "postgresql", "load_generator"}
    assert set(result["max_rate_per_s"]) == {"1", "2"} and result["ratio_2_to_1"] is not None
