"""Per-session EMG summaries and Table 3's comparison."""

from __future__ import annotations

import numpy as np
import pytest

from backend.emg.pipeline import EmgInputError
from backend.emg.summary import PAPER_TABLE3, compare_sessions, paper_table3_reductions, session_summary


def test_table3_reductions_from_the_printed_numbers():
    r = paper_table3_reductions()
    # Digest 000.4's reading: every assisted magnitude is smaller; ch2 and ch3 drop most.
    assert [round(v, 1) for v in r["rectus_femoris"]] == [31.5, 7.9]
    assert [round(v, 1) for v in r["vastus_medialis"]] == [43.7, 20.9]
    assert [round(v, 1) for v in r["vastus_lateralis"]] == [43.7, 20.5]
    assert all(v > 0 for pair in r.values() for v in pair)
    assert min(r["vastus_medialis"][0], r["vastus_lateralis"][0]) > r["rectus_femoris"][0]
    assert len(PAPER_TABLE3) == 3


def test_summary_and_comparison_of_two_sessions():
    rng = np.random.default_rng(0)
    loud = session_summary(rng.standard_normal((3, 5000)) * np.array([[1.0], [2.0], [3.0]]))
    quiet = session_summary(0.5 * rng.standard_normal((3, 5000)) * np.array([[1.0], [2.0], [3.0]]))
    rows = [c.as_row() for c in compare_sessions(loud, quiet)]
    assert [r["channel"] for r in rows] == ["rectus_femoris", "vastus_medialis", "vastus_lateralis"]
    for r in rows:
        assert r["rms_reduction_pct"] == pytest.approx(50.0, abs=3.0)
        assert r["mean_envelope_reduction_pct"] == pytest.approx(50.0, abs=3.0)
        assert r["unassisted_max"] > r["assisted_max"] > 0 > r["assisted_min"] > r["unassisted_min"]


def test_mismatched_sessions_are_refused():
    rng = np.random.default_rng(1)
    a = session_summary(rng.standard_normal((3, 2000)))
    b = session_summary(rng.standard_normal((3, 2000)), reference=[1.0, 1.0, 1.0])
    with pytest.raises(EmgInputError, match="normalised"):
        compare_sessions(a, b)
    with pytest.raises(EmgInputError, match="shorter than"):
        session_summary(np.zeros((3, 100)))
