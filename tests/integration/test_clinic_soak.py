"""The short clinic's day of ``bench.clinic_soak``: 3 sessions (one per device kind),
2 viewers each, a rotation every 10 s and one CPU hog, for 30 s.

It checks what must hold on any machine: no session faults or is refused, and
every session's viewers get samples. The speed figures (missed deadlines,
period error) are printed and kept, not asserted: they are the bench's
(``python -m bench.clinic_soak``)."""

from __future__ import annotations

import json

from bench.clinic_soak import run


def test_a_short_clinic_day_faults_no_session(tmp_path):
    result = run(duration_s=30.0, per_kind=1, viewers=2, rotate_s=10.0, hogs=1, log=lambda *_: None)
    (tmp_path / "clinic_soak.json").write_text(json.dumps(result, indent=2))
    print(json.dumps({k: result[k] for k in ("faulted_sessions", "missed_share_percent", "cpu_steal_percent", "machine_floor", "per_kind")}, indent=1))
    assert result["faults"] == [] and result["refused_starts"] == [], result
    assert result["sessions_run"] >= 4  # 3 at the start, then a rotation every 10 s (30 s from the last start)
    assert all(k["viewer_samples"] > 0 for k in result["per_kind"].values()), result["per_kind"]
    # The machine's floor was measured on every CPU, beside the figures.
    assert result["machine_floor"] and all(f.get("wakeups", 0) > 0 for f in result["machine_floor"]), result["machine_floor"]
