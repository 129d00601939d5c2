"""CSV records, configurations and subject data: bad input is refused with the row named."""

import io
import numpy as np
import pytest

from backend.identification.records import (
    RecordError,
    parse_configuration,
    read_record_csv,
    record_to_csv,
    validate_record,
)


def _csv(rows, header="t_s,force_N,displacement_m"):
    return io.StringIO(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")


def _good_rows(n=400):
    t = np.arange(n) * 1e-3
    return [(f"{ti:.3f}", f"{10 * np.sin(ti):.4f}", f"{0.001 * np.sin(ti):.6f}") for ti in t]


def test_reads_a_good_csv_in_any_column_order_and_round_trips():
    rows = _good_rows()
    text = "displacement_m,extra,t_s,force_N\n" + "\n".join(f"{d},x,{t},{f}" for t, f, d in rows) + "\n"
    rec = read_record_csv(io.StringIO(text), "2")
    assert rec.n_samples == 400 and rec.period_s == pytest.approx(1e-3)
    assert rec.configuration.angles_deg == (90.0, 50.0, -90.0)
    again = read_record_csv(io.StringIO(record_to_csv(rec)), "2")
    assert np.allclose(again.displacement_m, rec.displacement_m) and np.allclose(again.force_N, rec.force_N)


def test_missing_columns_are_named():
    with pytest.raises(RecordError, match="missing column\\(s\\) displacement_m"):
        read_record_csv(_csv([(0, 0)] * 300, header="t_s,force_N"), "1")


@pytest.mark.parametrize(
    "row, value, message",
    [
        (57, ("0.056", "nan", "0.0"), "row 57: force_N is nan"),
        (123, ("0.122", "1.0", "abc"), "row 123: displacement_m 'abc' is not a number"),
        (200, ("0.150", "1.0", "0.0"), "row 200: t_s 0.15 is not after the previous row's 0.198"),
        (300, ("0.299", "1.0", "0.025"), "row 300: displacement_m 0.025 is beyond the safe limit of 0.02 m"),
        (300, ("0.299", "1.0", "-0.031"), "row 300: displacement_m -0.031 is beyond the safe limit"),
        (250, ("0.2495", "1.0", "0.0"), "row 250: sampling interval"),
    ],
)
def test_bad_rows_are_named(row, value, message):
    rows = _good_rows()
    rows[row - 1] = value
    with pytest.raises(RecordError, match=message.replace("(", "\\(").replace(")", "\\)")):
        read_record_csv(_csv(rows), "1")


def test_too_short_and_empty_and_unreadable():
    with pytest.raises(RecordError, match="need at least"):
        read_record_csv(_csv(_good_rows(50)), "1")
    with pytest.raises(RecordError, match="empty file"):
        read_record_csv(io.StringIO(""), "1")
    with pytest.raises(RecordError, match="cannot read"):
        read_record_csv("/nonexistent/record.csv", "1")
    with pytest.raises(RecordError, match="1-D arrays"):
        validate_record([0, 1], [0], [0, 1])


def test_configurations():
    assert parse_configuration("4").angles_deg == (75.0, 10.0, -82.0)
    assert np.allclose(np.degrees(parse_configuration("custom:95,20,-95").angles_rad), [95, 20, -95])
    for bad in ("5", "custom:1,2", "custom:a,b,c", "custom:200,0,0", ""):
        with pytest.raises(RecordError):
            parse_configuration(bad)
