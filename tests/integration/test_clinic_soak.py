"""The short clinic's day of ``bench.clinic_soak``: 3 sessions (one per device kind),
2 viewers each, a rotation every 10 s and one CPU hog, for 30 s.

It checks what must hold on any machine: no session faults or is refused, and
every session's viewers get samples. The speed figures (missed deadlines,
period error) are printed and kept, not asserted: they are the bench's
(``python -m bench.clinic_soak``)."""

from __future__ import annotations

import json

from bench.clinic_soak import QUIET_FLOOR_P99_MS, _floor_during, _on_a_quiet_floor, run


def test_a_short_clinic_day_faults_no_session(tmp_path):
    result = run(duration_s=30.0, per_kind=1, viewers=2, rotate_s=10.0, hogs=1, log=lambda *_: None)
    (tmp_path / "clinic_soak.json").write_text(json.dumps(result, indent=2))
    print(json.dumps({k: result[k] for k in ("faulted_sessions", "missed_share_percent", "cpu_steal_percent", "machine_floor", "per_kind")}, indent=1))
    assert result["faults"] == [] and result["refused_starts"] == [], result
    assert result["sessions_run"] >= 4  # 3 at the start, then a rotation every 10 s (30 s from the last start)
    assert all(k["viewer_samples"] > 0 for k in result["per_kind"].values()), result["per_kind"]
    # The machine's floor was measured on every CPU, beside the figures.
    assert result["machine_floor"] and all(f.get("wakeups", 0) > 0 for f in result["machine_floor"]), result["machine_floor"]
    # Every session has its line, with the floor of the windows it ran in (the probes run from
    # before the first start, so each session meets at least one window).
    assert len(result["sessions"]) == result["sessions_run"], result["sessions"]
    assert all(s["floor_p99_ms_worst_window"] is not None and s["steal_ms_worst_window"] is not None
               for s in result["sessions"]), result["sessions"]
    quiet = result["on_a_quiet_floor"]
    assert quiet["of"] == result["sessions_run"] and 0 <= quiet["sessions"] <= quiet["of"], quiet


def test_a_session_meets_the_floor_windows_it_overlaps_on_every_cpu():
    floor = [{"windows_from_monotonic_s": 100.0, "window_s": 30.0, "window_p99_ms": [0.1, 0.9, 0.1]},
             {"windows_from_monotonic_s": 100.5, "window_s": 30.0, "window_p99_ms": [0.2, 0.1, 0.1]}]
    assert _floor_during(floor, 101.0, 120.0) == 0.2  # window 0 of both CPUs
    assert _floor_during(floor, 131.0, 140.0) == 0.9  # CPU 0's window 1 (CPU 1's window 0 ended at 130.5)
    assert _floor_during(floor, 125.0, 200.0) == 0.9
    assert _floor_during(floor, 300.0, 310.0) is None  # after the last window
    assert _floor_during([{"error": "no figures"}], 101.0, 120.0) is None
    steal = [{"windows_from_monotonic_s": 100.0, "window_s": 30.0, "window_p99_ms": [0.1, 0.1],
              "window_steal_ms": [20.0, 50.0]}]
    assert _floor_during(steal, 101.0, 120.0, "window_steal_ms") == 20.0
    assert _floor_during(steal, 101.0, 140.0, "window_steal_ms") == 50.0
    assert _floor_during(floor, 101.0, 120.0, "window_steal_ms") is None  # a probe without the figure


def test_only_sessions_on_a_quiet_floor_are_counted_there():
    def line(kind, p99, floor):
        return {"kind": kind, "period_error_p99_percent_of_period": p99, "floor_p99_ms_worst_window": floor}

    sessions = [line("cable", 4.0, 0.1), line("cable", 14.0, 0.9), line("cable", 6.0, QUIET_FLOOR_P99_MS - 0.01),
                line("knee_exo", 3.0, QUIET_FLOOR_P99_MS), line("pneumatic", 2.0, None), line("pneumatic", None, 0.1)]
    quiet = _on_a_quiet_floor(sessions)
    assert (quiet["sessions"], quiet["of"]) == (2, 6)
    assert quiet["per_kind"] == {"cable": {"sessions": 2, "period_error_p99_worst_percent_of_period": 6.0,
                                           "period_error_p99_median_percent_of_period": 5.0}}
