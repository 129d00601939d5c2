"""A session's report as a PDF: one to three A4 pages for the patient's file.

:func:`render_report` turns what the caller gathered (the session's facts, its
stored clinical summary, the recording's plot series and events, the stability
checks of its gains) into PDF bytes. Pure: no database, no recording, no HTTP
(:mod:`backend.review.report_job` gathers; :mod:`backend.review.views` serves
``GET /api/sessions/{id}/report.pdf``). It draws with reportlab, charts
included (``reportlab.graphics``: vector, no browser, no system library).

What is on it
-------------
* Page 1: patient (name and id), therapist, device (id and kind), mode, start,
  end and duration; the session's settings and gains with units; for the
  pneumatic rig, its gains' stability check (worst-case spectral radius over
  the robust set, the limit, the margin ``1 - spectral radius``); the clinical
  summary's headline (the same numbers as the progress view), the range of
  motion reached against planned and allowed, and the safety counts.
* Then the key plots on the recording's time axis (seconds since its first
  state frame), with the planned range dashed and the events marked: piston
  position or joint angles, force or torque (cable tensions for the cable
  robot), and for the knee the EMG RMS per muscle as bars.
* The events (start, stop, faults, e-stops, gain changes) with their times,
  the summary's notes, and a signature block (the therapist's name, lines for
  the date and the signature).

Every number carries its unit (``1`` marks a dimensionless one); EMG is shown
in mV (the summary keeps volts). Times are UTC. Should the content not fit
three pages (a long list of events), the report is drawn again, more compactly,
with fewer event rows.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import lru_cache
from io import BytesIO
from typing import Any
from xml.sax.saxutils import escape

import numpy as np
from reportlab.graphics.shapes import Drawing, Line, PolyLine, Polygon, Rect, String
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.pdfgen import canvas as rl_canvas
from reportlab.platypus import KeepTogether, Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

__all__ = [
    "SessionFacts",
    "MAX_PAGES",
    "PLOT_POINTS",
    "plot_channels",
    "format_number",
    "metric_rows",
    "render_report",
]

#: The report never runs longer than this (page 1 facts and numbers, then plots, events, signature).
MAX_PAGES = 3
#: Points per plotted channel: min/max buckets keep every peak, and the PDF stays small.
PLOT_POINTS = 600

_KIND_LABELS = {
    "pneumatic": "servo-pneumatic leg rig",
    "knee_exo": "knee exoskeleton (series elastic actuator)",
    "cable": "4-cable 2-DOF leg robot",
}
_EMG_LABELS = {"rectus_femoris": "rectus femoris", "vastus_medialis": "vastus medialis", "vastus_lateralis": "vastus lateralis"}
_RAD_TO_DEG = 180.0 / math.pi
_DIMENSIONLESS = "1"


@dataclass(frozen=True)
class SessionFacts:
    """What the report says about the session besides its recording.

    Attributes
    ----------
    session_id : str
    patient_id : int
    patient_name : str
    therapist_name : str
        The session's therapist (display name, else the user name).
    device_id, device_kind, mode, state : str
        As on the session's row (``device_kind``: ``pneumatic``, ``knee_exo``, ``cable``).
    started_at : datetime
        When the session started (timezone-aware; shown in UTC).
    stopped_at : datetime, optional
        When it ended (None while it runs).
    stop_reason : str, optional
    settings : dict
        The row's ``gains`` column: the pneumatic rig's admittance gains
        (``K_ad_N_per_m``, ``C_ad_N_s_per_m``, ``M_ad_kg``), the knee's
        ``assist`` settings and ``design``, the cable robot's ``resist``
        settings and ``calibration_id``.
    trajectory : dict, optional
        The row's ``trajectory`` (the pneumatic rig's: ``kind``, ``amplitude_m``, ``frequency_hz``).
    limits : dict
        The limits the law enforced, from the recording's metadata (names end in their unit).
    period_s : float, optional
        The control period.
    exported_by : str
        Who asked for the report (display name).
    generated_at : datetime, optional
        When it was made (default: now).
    """

    session_id: str
    patient_id: int
    patient_name: str
    therapist_name: str
    device_id: str
    device_kind: str
    mode: str
    state: str
    started_at: datetime
    stopped_at: datetime | None = None
    stop_reason: str | None = None
    settings: dict = field(default_factory=dict)
    trajectory: dict | None = None
    limits: dict = field(default_factory=dict)
    period_s: float | None = None
    exported_by: str = ""
    generated_at: datetime | None = None


# -- numbers, units and labels -----------------------------------------------------------------
def format_number(value: Any, *, scale: float = 1.0) -> str:
    """A number as the report prints it: about four significant digits, no exponent for usual values.

    Parameters
    ----------
    value : int, float or None
        None, NaN and infinities print as ``n/a``; booleans as ``yes``/``no``.
    scale : float
        Multiplies a float first (a unit change: ``1e3`` for V to mV).

    Returns
    -------
    str

    Examples
    --------
    >>> format_number(15000.0), format_number(12.3456), format_number(0.5), format_number(0.01234)
    ('15000', '12.35', '0.500', '0.0123')
    >>> format_number(3), format_number(None), format_number(-0.0001)
    ('3', 'n/a', '-0.000100')
    >>> format_number(0.000123, scale=1e3)
    '0.123'
    """
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)) and scale == 1.0:
        return f"{int(value):d}"
    try:
        v = float(value) * scale
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return "n/a"
    a = abs(v)
    if a == 0.0:
        return "0"
    if a >= 1000:
        text = f"{v:.0f}"
    elif a >= 100:
        text = f"{v:.1f}"
    elif a >= 10:
        text = f"{v:.2f}"
    elif a >= 0.1:
        text = f"{v:.3f}"
    elif a >= 1e-4:
        text = f"{v:.{2 - math.floor(math.log10(a))}f}"  # three significant digits, no exponent
    else:
        text = f"{v:.3g}"
    return "0" if text.lstrip("-").strip("0.") == "" else text


# Suffix of a summary key -> (unit shown, scale from the stored unit). Longest suffixes first.
_UNITS = (
    ("_N_m", "N·m", 1.0),
    ("_pct_mvc", "% MVC", 1.0),  # EMG normalised by the patient's reference contraction
    ("_pct", "%", 1.0),
    ("_mm", "mm", 1.0),
    ("_deg", "deg", 1.0),
    ("_V", "mV", 1e3),  # EMG is stored in volts; a clinician reads tens of microvolts better as mV
    ("_N", "N", 1.0),
    ("_s", "s", 1.0),
    ("_frames", "frames", 1.0),
    ("_events", "events", 1.0),
)

_HEADLINE_LABELS = {
    "duration_s": "Duration (controller active)",
    "stroke_min_mm": "Piston stroke reached, lowest",
    "stroke_max_mm": "Piston stroke reached, highest",
    "stroke_span_mm": "Piston stroke reached, span",
    "stroke_span_of_planned_pct": "Stroke span, share of planned",
    "peak_interaction_force_N": "Interaction force, peak |F|",
    "mean_abs_interaction_force_N": "Interaction force, mean |F|",
    "tracking_error_rms_mm": "Piston tracking error, RMS",
    "knee_min_deg": "Knee angle reached, lowest",
    "knee_max_deg": "Knee angle reached, highest",
    "knee_span_deg": "Knee range reached, span",
    "knee_span_of_planned_pct": "Knee span, share of planned",
    "hip_min_deg": "Hip angle reached, lowest",
    "hip_max_deg": "Hip angle reached, highest",
    "hip_span_deg": "Hip range reached, span",
    "hip_span_of_planned_pct": "Hip span, share of planned",
    "peak_exo_torque_N_m": "Exoskeleton torque, peak |T|",
    "mean_abs_exo_torque_N_m": "Exoskeleton torque, mean |T|",
    "peak_muscle_torque_N_m": "Muscle torque, peak |T|",
    "mean_abs_muscle_torque_N_m": "Muscle torque, mean |T|",
    "assistance_share_pct": "Exoskeleton share of knee torque",
    "knee_tracking_error_rms_deg": "Knee tracking error, RMS",
    "carriage_tracking_error_rms_mm": "SEA carriage tracking error, RMS",
    "peak_cable_torque_hip_N_m": "Cable torque at the hip, peak |T|",
    "peak_cable_torque_knee_N_m": "Cable torque at the knee, peak |T|",
    "mean_abs_cable_torque_hip_N_m": "Cable torque at the hip, mean |T|",
    "mean_abs_cable_torque_knee_N_m": "Cable torque at the knee, mean |T|",
    "peak_patient_torque_hip_N_m": "Patient torque at the hip (estimated), peak |T|",
    "peak_patient_torque_knee_N_m": "Patient torque at the knee (estimated), peak |T|",
    "peak_cable_tension_N": "Cable tension, peak",
    "opposition_share_pct": "Cables opposing the patient (torque vector), share of samples",
    "hip_tracking_error_rms_deg": "Hip tracking error, RMS",
    "lost_frames": "Lost frames",
    "fault_events": "Faults",
    "estop_events": "E-stops",
    **{f"emg_{m}_rms_V": f"EMG {label}, RMS" for m, label in _EMG_LABELS.items()},
    **{f"emg_{m}_rms_pct_mvc": f"EMG {label}, RMS, share of the reference contraction" for m, label in _EMG_LABELS.items()},
}


def _unit_of(key: str) -> tuple[str, float]:
    for suffix, unit, scale in _UNITS:
        if key.endswith(suffix):
            return unit, scale
    return _DIMENSIONLESS, 1.0


def _label_of(key: str) -> str:
    if key in _HEADLINE_LABELS:
        return _HEADLINE_LABELS[key]
    stem = key
    for suffix, _, _ in _UNITS:
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    return stem.replace("_", " ").capitalize()


def metric_rows(summary: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """The headline of a clinical summary as the report prints it.

    Parameters
    ----------
    summary : mapping
        A :func:`backend.review.clinical.clinical_summary` result.

    Returns
    -------
    list of (label, value, unit)
        One row per headline key, in the summary's order; ``value`` as
        :func:`format_number` prints it (in ``unit``: EMG in mV).

    Examples
    --------
    >>> metric_rows({"headline": {"duration_s": 12.5, "emg_rectus_femoris_rms_V": 0.000123}})
    [('Duration (controller active)', '12.50', 's'), ('EMG rectus femoris, RMS', '0.123', 'mV')]
    >>> metric_rows({"headline": {"emg_vastus_medialis_rms_pct_mvc": 31.25}})
    [('EMG vastus medialis, RMS, share of the reference contraction', '31.25', '% MVC')]
    """
    rows = []
    for key, value in (summary.get("headline") or {}).items():
        unit, scale = _unit_of(key)
        rows.append((_label_of(key), format_number(value, scale=scale), unit))
    return rows


def _when(value: datetime | None) -> str:
    if value is None:
        return "n/a"
    if value.tzinfo is None:  # stored times are UTC (SQLite returns them naive)
        value = value.replace(tzinfo=timezone.utc)
    return value.astimezone(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")


def _duration(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "n/a"
    if seconds < 60:
        return f"{format_number(float(seconds))} s"
    minutes, rest = divmod(seconds, 60.0)
    return f"{int(minutes)} min {rest:04.1f} s ({seconds:.1f} s)"


# -- plots: which channels, how they are shown ----------------------------------------------------
@dataclass(frozen=True)
class _Trace:
    channel: str
    label: str
    scale: float = 1.0  # stored unit -> shown unit (m -> mm, rad -> deg; negative: the clinical sign)
    colour: Any = colors.HexColor("#1f77b4")
    rom: str | None = None  # the range_of_motion entry whose planned range is drawn in this colour


@dataclass(frozen=True)
class _Chart:
    title: str
    unit: str
    traces: tuple[_Trace, ...]


_BLUE, _ORANGE, _GREEN, _RED, _PURPLE = (colors.HexColor(c) for c in ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"))

_CHARTS: dict[str, tuple[_Chart, ...]] = {
    "pneumatic": (
        _Chart("Piston position", "mm", (
            _Trace("x_m", "measured x", 1e3, _BLUE, rom="stroke"),
            _Trace("x_c_m", "commanded x_c", 1e3, _ORANGE),
        )),
        _Chart("Interaction force", "N", (_Trace("force_N", "measured force", 1.0, _GREEN),)),
    ),
    "knee_exo": (
        _Chart("Knee angle (flexion positive)", "deg", (_Trace("knee_angle_rad", "knee angle", _RAD_TO_DEG, _BLUE, rom="knee"),)),
        _Chart("Torque at the knee", "N·m", (
            _Trace("sea_torque_N_m", "exoskeleton (SEA)", 1.0, _GREEN),
            _Trace("muscle_torque_N_m", "muscle", 1.0, _PURPLE),
        )),
    ),
    "cable": (
        # theta_hip is hip extension positive (seed 001's frame): the report shows flexion positive, as the summary does.
        _Chart("Hip and knee angles (flexion positive)", "deg", (
            _Trace("theta_hip_rad", "hip", -_RAD_TO_DEG, _BLUE, rom="hip"),
            _Trace("theta_knee_rad", "knee", _RAD_TO_DEG, _ORANGE, rom="knee"),
        )),
        _Chart("Cable tensions applied", "N", tuple(
            _Trace(f"f{i}_N", f"f{i}", 1.0, c) for i, c in zip(range(1, 5), (_BLUE, _ORANGE, _GREEN, _PURPLE))
        )),
    ),
}


def plot_channels(device_kind: str) -> tuple[str, ...]:
    """The recording channels the report plots for a device kind (empty for an unknown kind).

    Examples
    --------
    >>> plot_channels("pneumatic")
    ('x_m', 'x_c_m', 'force_N')
    """
    return tuple(t.channel for chart in _CHARTS.get(device_kind, ()) for t in chart.traces)


def _nice_ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """Round tick values (1, 2, 5 times a power of ten) covering ``[lo, hi]``."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(target, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1, 2, 5, 10) if m * power >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    v = first
    while v <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(v) < 1e-12 * step else v)
        v += step
    return ticks


def _tick_text(v: float, ticks: Sequence[float]) -> str:
    """A tick's label with as many decimals as the step needs (0.2 apart: one; 0.05 apart: two)."""
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else abs(v) or 1.0
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    while decimals < 6 and abs(round(step, decimals) - step) > 1e-9 * step:
        decimals += 1
    return f"{v:.{decimals}f}"


_EVENT_COLOURS = {"fault": _RED, "estop": _RED, "gain_change": colors.HexColor("#7f7f7f")}


def _time_chart(chart: _Chart, series: Mapping[str, Any], summary: Mapping[str, Any], events: Sequence[dict],
                width: float, height: float) -> Drawing:
    """A time chart: each trace's mean line with its min..max band, planned ranges dashed, events marked."""
    d = Drawing(width, height)
    left, right, bottom, top = 44.0, 6.0, 24.0, 34.0  # the top holds the title, the legend and the events' names
    pw, ph = width - left - right, height - bottom - top
    d.add(String(0, height - 10, f"{chart.title} [{chart.unit}]", fontName=_font(bold=True), fontSize=9))
    t = np.asarray(series.get("t_s", ()), dtype=float) if series else np.zeros(0)
    channels = (series or {}).get("channels", {})
    traces = []
    for tr in chart.traces:
        c = channels.get(tr.channel)
        if c is None or not len(t):
            continue
        lo, mid, hi = (np.asarray(c[k], dtype=float) * tr.scale for k in ("min", "mean", "max"))
        lo, hi = np.fmin(lo, hi), np.fmax(lo, hi)  # a negative scale swaps them
        if not np.any(np.isfinite(mid)):
            continue
        traces.append((tr, lo, mid, hi))
    bands = []
    rom = summary.get("range_of_motion") or {}
    for tr, *_ in traces:
        entry = rom.get(tr.rom) if tr.rom else None
        if entry:
            unit = entry.get("unit", "")
            a, b = entry.get(f"planned_min_{unit}"), entry.get(f"planned_max_{unit}")
            if a is not None and b is not None:
                bands.append((tr, float(a), float(b)))
    # Legend, right-aligned on the title's line below it.
    x = 0.0
    legend_y = height - 21
    for tr, *_ in traces:
        d.add(Line(x, legend_y + 3, x + 12, legend_y + 3, strokeColor=tr.colour, strokeWidth=1.5))
        d.add(String(x + 15, legend_y, tr.label, fontName=_font(), fontSize=7))
        x += 22 + pdfmetrics.stringWidth(tr.label, _font(), 7)
    if bands:
        d.add(Line(x, legend_y + 3, x + 12, legend_y + 3, strokeColor=colors.black, strokeWidth=0.8, strokeDashArray=[3, 2]))
        d.add(String(x + 15, legend_y, "planned range", fontName=_font(), fontSize=7))
    d.add(Rect(left, bottom, pw, ph, strokeColor=colors.HexColor("#999999"), strokeWidth=0.5, fillColor=None))
    if not traces:
        d.add(String(left + pw / 2, bottom + ph / 2, "no samples recorded", fontName=_font(), fontSize=8, textAnchor="middle"))
        return d
    t0, t1 = float(t[0]), float(t[-1])
    if t1 <= t0:
        t1 = t0 + 1.0
    values = [v for _, lo, _, hi in traces for v in (np.nanmin(lo), np.nanmax(hi))] + [v for _, a, b in bands for v in (a, b)]
    v0, v1 = float(np.nanmin(values)), float(np.nanmax(values))
    pad = 0.06 * (v1 - v0) if v1 > v0 else max(1.0, abs(v0) * 0.1)
    v0, v1 = v0 - pad, v1 + pad

    def sx(tt):
        return left + (np.asarray(tt, dtype=float) - t0) / (t1 - t0) * pw

    def sy(vv):
        return bottom + (np.asarray(vv, dtype=float) - v0) / (v1 - v0) * ph

    grid = colors.HexColor("#dddddd")
    yt = _nice_ticks(v0, v1, 5)
    for v in yt:
        y = float(sy(v))
        d.add(Line(left, y, left + pw, y, strokeColor=grid, strokeWidth=0.4))
        d.add(String(left - 3, y - 2.5, _tick_text(v, yt), fontName=_font(), fontSize=7, textAnchor="end"))
    xt = _nice_ticks(t0, t1, 8)
    for v in xt:
        x = float(sx(v))
        d.add(Line(x, bottom, x, bottom - 2, strokeColor=colors.black, strokeWidth=0.5))
        d.add(String(x, bottom - 10, _tick_text(v, xt), fontName=_font(), fontSize=7, textAnchor="middle"))
    d.add(String(left + pw, bottom - 20, "time since the recording's start [s]", fontName=_font(), fontSize=7, textAnchor="end"))
    for e in events:
        te = e.get("t_s")
        if te is None or not (t0 <= te <= t1):
            continue
        colour = _EVENT_COLOURS.get(e.get("kind"), colors.HexColor("#aaaaaa"))
        x = float(sx(te))
        d.add(Line(x, bottom, x, bottom + ph, strokeColor=colour, strokeWidth=0.6, strokeDashArray=[1, 2]))
        near_end = x > left + pw - 40  # a name past the frame's right edge would be cut off
        d.add(String(x - 1.5 if near_end else x + 1.5, bottom + ph + 2, str(e.get("kind", "")), fontName=_font(), fontSize=6,
                     fillColor=colour, textAnchor="end" if near_end else "start"))
    for tr, a, b in bands:
        for v in (a, b):
            y = float(sy(v))
            d.add(Line(left, y, left + pw, y, strokeColor=tr.colour, strokeWidth=0.8, strokeDashArray=[3, 2]))
    for tr, lo, mid, hi in traces:
        ok = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(mid)
        xs, ylo, yhi, ymid = sx(t[ok]), sy(lo[ok]), sy(hi[ok]), sy(mid[ok])
        if np.any(yhi - ylo > 0.5):  # decimated: show the bucket's spread, so no peak hides in the mean
            upper = [float(p) for pair in zip(xs, yhi) for p in pair]
            lower = [float(p) for pair in zip(xs[::-1], ylo[::-1]) for p in pair]
            band = upper + lower
            d.add(Polygon(band, fillColor=tr.colour, fillOpacity=0.25, strokeColor=None, strokeWidth=0))
        d.add(PolyLine([float(p) for pair in zip(xs, ymid) for p in pair], strokeColor=tr.colour, strokeWidth=0.9))
    return d


def _emg_chart(summary: Mapping[str, Any], width: float, height: float) -> Drawing | None:
    """EMG RMS per muscle as bars (mV), or None without an EMG summary."""
    channels = ((summary.get("emg") or {}).get("channels") or {})
    bars = [(_EMG_LABELS.get(name, name.replace("_", " ")), (c or {}).get("rms_V")) for name, c in channels.items()]
    if not bars:
        return None
    d = Drawing(width, height)
    left, right, bottom, top = 44.0, 6.0, 16.0, 16.0
    pw, ph = width - left - right, height - bottom - top
    normalised = summary.get("emg_normalisation") or "none"
    d.add(String(0, height - 10, f"EMG RMS per muscle [mV] (normalisation: {normalised})", fontName=_font(bold=True), fontSize=9))
    values_mV = [v * 1e3 for _, v in bars if v is not None and math.isfinite(v)]
    top_mV = max(values_mV) if values_mV else 1.0
    ticks = _nice_ticks(0.0, top_mV * 1.15 or 1.0, 4)
    if len(ticks) > 1 and ticks[-1] < top_mV * 1.15:  # end the axis on a labelled tick above the tallest bar
        ticks.append(ticks[-1] + (ticks[1] - ticks[0]))
    v1 = ticks[-1] if len(ticks) > 1 else top_mV * 1.15 or 1.0
    d.add(Rect(left, bottom, pw, ph, strokeColor=colors.HexColor("#999999"), strokeWidth=0.5, fillColor=None))
    for v in ticks:
        y = bottom + v / v1 * ph
        d.add(Line(left, y, left + pw, y, strokeColor=colors.HexColor("#dddddd"), strokeWidth=0.4))
        d.add(String(left - 3, y - 2.5, _tick_text(v, ticks), fontName=_font(), fontSize=7, textAnchor="end"))
    slot = pw / len(bars)
    for i, (label, v) in enumerate(bars):
        cx = left + slot * (i + 0.5)
        d.add(String(cx, bottom - 10, label, fontName=_font(), fontSize=7, textAnchor="middle"))
        if v is None or not math.isfinite(v):
            d.add(String(cx, bottom + 4, "n/a", fontName=_font(), fontSize=7, textAnchor="middle"))
            continue
        h = v * 1e3 / v1 * ph
        d.add(Rect(cx - slot * 0.2, bottom, slot * 0.4, h, fillColor=_BLUE, strokeColor=None))
        d.add(String(cx, bottom + h + 3, f"{format_number(v, scale=1e3)} mV", fontName=_font(), fontSize=7, textAnchor="middle"))
    return d


# -- fonts, styles, page furniture --------------------------------------------------------------
# DejaVu Sans (Debian's fonts-dejavu-core) covers the names of most alphabets; reportlab's own
# Vera is the fallback everywhere (Latin-1). TrueType either way, embedded as a subset.
_FONT_CANDIDATES = (
    ("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"),
)


@lru_cache(maxsize=1)
def _fonts() -> tuple[str, str]:
    for regular, bold in _FONT_CANDIDATES:
        if os.path.isfile(regular) and os.path.isfile(bold):
            try:
                pdfmetrics.registerFont(TTFont("ReportSans", regular))
                pdfmetrics.registerFont(TTFont("ReportSans-Bold", bold))
                return "ReportSans", "ReportSans-Bold"
            except Exception:  # noqa: BLE001 - an unreadable font file: the bundled one will do
                continue
    pdfmetrics.registerFont(TTFont("ReportVera", "Vera.ttf"))
    pdfmetrics.registerFont(TTFont("ReportVera-Bold", "VeraBd.ttf"))
    return "ReportVera", "ReportVera-Bold"


def _font(bold: bool = False) -> str:
    return _fonts()[1 if bold else 0]


@lru_cache(maxsize=1)
def _styles() -> dict[str, ParagraphStyle]:
    base = getSampleStyleSheet()
    regular, bold = _fonts()
    return {
        "title": ParagraphStyle("title", parent=base["Title"], fontName=bold, fontSize=16, leading=19, spaceAfter=2, alignment=0),
        "subtitle": ParagraphStyle("subtitle", parent=base["Normal"], fontName=regular, fontSize=9, leading=11,
                                   textColor=colors.HexColor("#444444"), spaceAfter=6),
        "h2": ParagraphStyle("h2", parent=base["Heading2"], fontName=bold, fontSize=11, leading=13, spaceBefore=7, spaceAfter=3),
        "cell": ParagraphStyle("cell", parent=base["Normal"], fontName=regular, fontSize=8, leading=9.6),
        "cellb": ParagraphStyle("cellb", parent=base["Normal"], fontName=bold, fontSize=8, leading=9.6),
        "small": ParagraphStyle("small", parent=base["Normal"], fontName=regular, fontSize=7.5, leading=9,
                                textColor=colors.HexColor("#444444")),
    }


def _p(text: Any, style: str = "cell") -> Paragraph:
    # Paragraph reads XML markup: a name such as "A <b> & C" must come out as written.
    return Paragraph(escape(str(text)), _styles()[style])


def _table(rows: list[list[Any]], widths: Sequence[float], *, header: bool = True, zebra: bool = True) -> Table:
    cells = [[c if isinstance(c, Paragraph) else _p(c, "cellb" if header and i == 0 else "cell") for c in row]
             for i, row in enumerate(rows)]
    table = Table(cells, colWidths=list(widths), repeatRows=1 if header else 0, hAlign="LEFT")
    style = [
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("TOPPADDING", (0, 0), (-1, -1), 1.5),
        ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
        ("LEFTPADDING", (0, 0), (-1, -1), 3),
        ("RIGHTPADDING", (0, 0), (-1, -1), 3),
        ("LINEBELOW", (0, -1), (-1, -1), 0.4, colors.HexColor("#bbbbbb")),
    ]
    if header:
        style += [("LINEBELOW", (0, 0), (-1, 0), 0.6, colors.black), ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#eeeeee"))]
    if zebra:
        for r in range(1 if header else 0, len(rows)):
            if (r % 2 == 0) == header:
                style.append(("BACKGROUND", (0, r), (-1, r), colors.HexColor("#f6f6f6")))
    table.setStyle(TableStyle(style))
    return table


def _numbered_canvas(facts: SessionFacts, counter: list[int]):
    """A canvas class that writes each page's header and "page i of n" footer once the count is known."""
    regular, _ = _fonts()
    generated = _when(facts.generated_at or datetime.now(timezone.utc))
    exported = f" by {facts.exported_by}" if facts.exported_by else ""

    class NumberedCanvas(rl_canvas.Canvas):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._pages: list[dict] = []

        def showPage(self):  # noqa: N802 - reportlab's name
            self._pages.append(dict(self.__dict__))
            self._startPage()

        def save(self):
            counter.append(len(self._pages))
            for state in self._pages:
                self.__dict__.update(state)
                self._furniture(len(self._pages))
                super().showPage()
            super().save()

        def _furniture(self, total: int) -> None:
            width, height = A4
            self.setFont(regular, 7.5)
            self.setFillColor(colors.HexColor("#555555"))
            self.drawString(15 * mm, height - 10 * mm, "Rehab console - session report")
            self.drawRightString(width - 15 * mm, height - 10 * mm, f"session {facts.session_id}")
            self.drawString(15 * mm, 9 * mm, f"Patient id {facts.patient_id} - generated {generated}{exported}")
            self.drawRightString(width - 15 * mm, 9 * mm, f"page {self._pageNumber} of {total}")

    return NumberedCanvas


# -- sections -------------------------------------------------------------------------------------
_W = A4[0] - 30 * mm  # text width


def _facts_section(facts: SessionFacts, summary: Mapping[str, Any]) -> list:
    kind = _KIND_LABELS.get(facts.device_kind, facts.device_kind)
    state = facts.state + (f" ({facts.stop_reason})" if facts.stop_reason else "")
    duration = _duration(summary.get("duration_s"))
    recording = _duration(summary.get("recording_duration_s"))
    pairs = [
        ("Patient", facts.patient_name, "Patient id", str(facts.patient_id)),
        ("Therapist", facts.therapist_name or "n/a", "Mode", facts.mode),
        ("Device", f"{facts.device_id} ({kind})", "State", state),
        ("Started", _when(facts.started_at), "Ended", _when(facts.stopped_at)),
        ("Duration", f"{duration} with the controller active; recording {recording}", "Control period",
         f"{format_number(facts.period_s * 1e3)} ms" if facts.period_s else "n/a"),
    ]
    rows = [[_p(a, "cellb"), _p(b), _p(c, "cellb"), _p(e)] for a, b, c, e in pairs]
    table = Table(rows, colWidths=[22 * mm, _W / 2 - 22 * mm, 28 * mm, _W / 2 - 28 * mm], hAlign="LEFT")
    table.setStyle(TableStyle([
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("TOPPADDING", (0, 0), (-1, -1), 1.5), ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
        ("LEFTPADDING", (0, 0), (-1, -1), 3),
        ("LINEABOVE", (0, 0), (-1, 0), 0.6, colors.black), ("LINEBELOW", (0, -1), (-1, -1), 0.6, colors.black),
    ]))
    return [
        _p("Session report", "title"),
        _p(f"{facts.patient_name} - {kind} - {facts.mode} - {_when(facts.started_at)}", "subtitle"),
        table,
    ]


def _num_row(label: str, value: Any, unit: str, *, scale: float = 1.0) -> list[str]:
    return [label, format_number(value, scale=scale), unit]


def _range_text(r: Any, *, scale: float = 1.0, unit: str = "") -> str:
    if not r or len(r) != 2 or r[0] is None or r[1] is None:
        return "n/a"
    lo, hi = sorted((float(r[0]) * scale, float(r[1]) * scale))
    return f"{format_number(lo)} to {format_number(hi)}" + (f" {unit}" if unit else "")


def _settings_rows(facts: SessionFacts) -> list[list[str]]:
    """Setting, value, unit: the row's settings and the limits the law enforced, per kind."""
    s, lim, rows = facts.settings or {}, facts.limits or {}, []
    if facts.device_kind == "pneumatic":
        rows += [
            _num_row("Admittance stiffness K_ad", s.get("K_ad_N_per_m"), "N/m"),
            _num_row("Admittance damping C_ad", s.get("C_ad_N_s_per_m"), "N·s/m"),
            _num_row("Admittance inertia M_ad", s.get("M_ad_kg"), "kg"),
        ]
        t = facts.trajectory or {}
        if t:
            rows.append(["Trajectory", str(t.get("kind", "n/a")), "-"])
            rows.append(_num_row("Trajectory amplitude", t.get("amplitude_m"), "mm", scale=1e3))
            rows.append(_num_row("Trajectory frequency", t.get("frequency_hz"), "Hz"))
        if lim.get("x_c_m"):
            rows.append(["Commanded position range (enforced)", _range_text(lim["x_c_m"], scale=1e3), "mm"])
        if lim.get("max_force_N") is not None:
            rows.append(_num_row("Interaction force limit", lim["max_force_N"], "N"))
    elif facts.device_kind == "knee_exo":
        a, design = s.get("assist") or {}, s.get("design") or {}
        if facts.mode == "active-assisted":
            rows += [
                _num_row("Design bandwidth w_f", a.get("w_f_rad_s"), "rad/s"),
                _num_row("Comfort (phase) bound delta", a.get("delta"), _DIMENSIONLESS),
            ]
            ofac = design.get("ofac") or {}
            rows += [
                _num_row("Designed OFAC gain alpha", ofac.get("alpha"), _DIMENSIONLESS),
                _num_row("Designed OFAC gain beta", ofac.get("beta"), "s"),
            ]
            if design.get("bands"):
                n = len(design["bands"])
                bands = f"{n} band{'s' if n != 1 else ''} over 0 to {format_number(a.get('w_f_rad_s'))}"
                rows.append(["Fuzzy OFAC schedule", bands, "rad/s"])
            ratio = design.get("assistance_ratio") or {}
            for name, label in (("ofac", "OFAC"), ("fuzzy_ofac", "fuzzy OFAC")):
                if ratio.get(name) is not None:
                    rows.append(_num_row(f"Assistance ratio, {label} (design)", ratio[name], _DIMENSIONLESS))
            if design.get("worst_phase_ratio") is not None:
                rows.append(_num_row("Worst phase ratio (design, bound delta)", design["worst_phase_ratio"], _DIMENSIONLESS))
            margin = knee_stability_margin(design)
            if margin is not None:
                rows.append(_num_row("Stability margin, eq. 35 (1 unassisted, 0 edge)", margin, _DIMENSIONLESS))
        elif facts.mode == "active-resistive":
            rows += [_num_row("Resistive gain alpha", a.get("alpha"), _DIMENSIONLESS),
                     _num_row("Resistive gain beta", a.get("beta_s"), "s")]
        else:
            rows += [
                _num_row("Passive swing frequency", a.get("frequency_rad_s"), "rad/s"),
                _num_row("Passive swing amplitude", a.get("amplitude_rad"), "deg", scale=_RAD_TO_DEG),
                _num_row("Passive swing mean angle", a.get("mean_rad"), "deg", scale=_RAD_TO_DEG),
            ]
        if lim.get("knee_rom_rad"):
            rows.append(["Knee range of motion (enforced)", _range_text(lim["knee_rom_rad"], scale=_RAD_TO_DEG), "deg"])
        if lim.get("max_torque_N_m") is not None:
            rows.append(_num_row("Knee torque limit", lim["max_torque_N_m"], "N·m"))
    elif facts.device_kind == "cable":
        r = s.get("resist") or {}
        rows += [
            _num_row("Torque/position share alpha", r.get("alpha"), _DIMENSIONLESS),
            _num_row("Torque gain K_tau", r.get("K_tau"), _DIMENSIONLESS),
            _num_row("Estimator window N_d", r.get("N_d"), "samples"),
            _num_row("Desired inertia M_d", r.get("M_d_Nms2_per_rad"), "N·m·s²/rad"),
            _num_row("Desired damping C_d", r.get("C_d_Nms_per_rad"), "N·m·s/rad"),
            _num_row("Desired stiffness K_d", r.get("K_d_Nm_per_rad"), "N·m/rad"),
            ["Cable tension range", _range_text((r.get("f_min_N"), r.get("f_max_N"))), "N"],
            _num_row("Tension step limit", r.get("df_max_N"), "N"),
        ]
        if r.get("lag_compensation"):
            rows.append(["Torque lag compensation", str(r["lag_compensation"]), "-"])
        rows.append(["tau_m calibration used", "none" if s.get("calibration_id") is None else f"id {s['calibration_id']}", "-"])
        if lim.get("rom_rad") and len(lim["rom_rad"]) == 2:
            hip, knee = lim["rom_rad"]
            rows.append(["Hip range of motion (enforced, flexion positive)", _range_text(hip, scale=-_RAD_TO_DEG), "deg"])
            rows.append(["Knee range of motion (enforced)", _range_text(knee, scale=_RAD_TO_DEG), "deg"])
        if lim.get("max_torque_Nm") is not None:
            rows.append(_num_row("Joint torque limit", lim["max_torque_Nm"], "N·m"))
    else:
        rows += [[k, format_number(v) if isinstance(v, (int, float)) else str(v), _unit_of(k)[0]] for k, v in s.items()]
    return rows


def knee_stability_margin(design: Mapping[str, Any]) -> float | None:
    """The knee schedule's Routh-Hurwitz margin: min over the bands of M_a/M_h, B_a/B_h, K_a/K_h (eq. 35).

    The assisted second-order system is stable while every coefficient stays
    positive; the margin says how much of the unassisted coefficient is left in
    the band that takes the most (1: no assistance, 0: the edge). None without
    the design's parameters and bands.

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> knee_stability_margin({"params": TABLE2_PARAMS.as_dict(), "bands": [{"alpha": 1.0, "beta": 0.0}]})
    1.0
    >>> knee_stability_margin({"bands": []}) is None
    True
    """
    from backend.assist.admittance import OneDofParams, assisted_coefficients

    bands = design.get("bands") or []
    try:
        p = OneDofParams(**design["params"])
    except (KeyError, TypeError, ValueError):
        return None
    ratios = []
    for band in bands:
        m, b, k = assisted_coefficients(p, band["alpha"], band["beta"])
        ratios += [float(m) / p.M_h_kg_m2, float(b) / p.B_h_N_m_s_per_rad, float(k) / p.K_h_N_m_per_rad]
    return min(ratios) if ratios else None


def _stability_section(checks: Sequence[Mapping[str, Any]]) -> list:
    """The pneumatic gains' stability check(s): worst-case spectral radius against the limit, and the margin."""
    if not checks:
        return []
    rows = [["Gains", "K_ad [N/m]", "C_ad [N·s/m]", "M_ad [kg]", "Worst-case spectral radius [1]", "Required below [1]",
             "Margin 1 - radius [1]", "Verdict"]]
    for c in checks:
        if c.get("error"):
            rows.append([c.get("label", ""), format_number(c.get("K_ad_N_per_m")), format_number(c.get("C_ad_N_s_per_m")),
                         format_number(c.get("M_ad_kg")), "n/a", "n/a", "n/a", f"not checked: {c['error']}"])
            continue
        verdict = "inside the stable region" if c.get("ok") else "OUTSIDE the stable region"
        rows.append([
            c.get("label", ""), format_number(c.get("K_ad_N_per_m")), format_number(c.get("C_ad_N_s_per_m")),
            format_number(c.get("M_ad_kg")), format_number(c.get("spectral_radius")),
            format_number(c.get("max_spectral_radius")), format_number(c.get("margin")), verdict,
        ])
    first = checks[0]
    leg = first.get("leg_source") or "the rig profile's leg"
    cases = first.get("n_cases")
    text = (f"Checked against the robust stability region of seed 002 over the planned stroke and {leg}"
            + (f" ({cases} cases)" if cases else "") + ". The spectral radius is the factor by which a disturbance "
            "shrinks each control period, in the worst case (unit 1: dimensionless); below 1 it dies out, and the "
            "required bound keeps a margin from that.")
    widths = [30 * mm, 17 * mm, 19 * mm, 15 * mm, 26 * mm, 17 * mm, 24 * mm]
    widths.append(_W - sum(widths))
    return [_p("Stability of the gains", "h2"), _table(rows, widths), _p(text, "small")]


def _rom_section(summary: Mapping[str, Any]) -> list:
    rom = summary.get("range_of_motion") or {}
    if not rom:
        return []
    names = {"stroke": "Piston stroke", "knee": "Knee (flexion positive)", "hip": "Hip (flexion positive)"}
    rows = [["Joint", "Reached", "Planned", "Planned from", "Allowed (enforced)", "Span of planned [%]"]]
    for key, e in rom.items():
        u = e.get("unit", "")
        rows.append([
            names.get(key, key),
            _range_text((e.get(f"reached_min_{u}"), e.get(f"reached_max_{u}")), unit=u),
            _range_text((e.get(f"planned_min_{u}"), e.get(f"planned_max_{u}")), unit=u),
            (e.get("planned_source") or "n/a").replace("_", " "),
            _range_text((e.get(f"allowed_min_{u}"), e.get(f"allowed_max_{u}")), unit=u),
            format_number(e.get("span_of_planned_pct")),
        ])
    widths = [34 * mm, 30 * mm, 30 * mm, 26 * mm, 30 * mm]
    widths.append(_W - sum(widths))
    return [_p("Range of motion", "h2"), _table(rows, widths)]


def _metrics_section(summary: Mapping[str, Any]) -> list:
    rows = [["Metric", "Value", "Unit"], *[list(r) for r in metric_rows(summary)]]
    shares = summary.get("shares") or {}
    extra = (
        ("assisting_time_pct", "Time exoskeleton and muscle push the same way"),
        ("opposition_share_hip_pct", "Cables opposing the patient at the hip"),
        ("opposition_share_knee_pct", "Cables opposing the patient at the knee"),
    )
    for key, label in extra:
        if shares.get(key) is not None:
            rows.append([label, format_number(shares[key]), "%"])
    half = (len(rows) + 1) // 2 if len(rows) > 14 else len(rows)
    if half == len(rows):
        return [_p("Clinical summary", "h2"), _table(rows, [100 * mm, 25 * mm, 20 * mm])]
    # Long headlines (knee, cable) in two columns side by side, so page 1 holds them.
    left, right = rows[:half], [rows[0], *rows[half:]]
    col = [_W / 2 * 0.62, _W / 2 * 0.2, _W / 2 * 0.18 - 3]
    outer = Table([[_table(left, col), _table(right, col)]], colWidths=[_W / 2, _W / 2], hAlign="LEFT")
    outer.setStyle(TableStyle([("VALIGN", (0, 0), (-1, -1), "TOP"), ("LEFTPADDING", (0, 0), (-1, -1), 0),
                               ("RIGHTPADDING", (0, 0), (-1, -1), 3)]))
    return [_p("Clinical summary", "h2"), outer]


def _safety_section(summary: Mapping[str, Any]) -> list:
    s = summary.get("safety") or {}
    if not s:
        return []
    # The validator's counters include the frames it accepted and the gaps between them: neither is a rejection.
    rejected = {k: v for k, v in (s.get("live_rejected") or {}).items()
                if k not in ("accepted", "gap") and isinstance(v, (int, float))}
    reasons = ", ".join(f"{k} {int(v)}" for k, v in rejected.items() if v)
    items = [
        ("State frames recorded", s.get("frames"), "frames"),
        ("Lost frames", s.get("lost_frames"), "frames"),
        ("Repeated or reordered", s.get("repeated_or_reordered_frames"), "frames"),
        ("Undecodable", s.get("undecodable_frames"), "frames"),
        ("With a non-finite value", s.get("non_finite_frames"), "frames"),
        ("Commands sent", s.get("commands"), "commands"),
        ("Commands without their state frame", s.get("commands_unmatched"), "commands"),
        ("Safe state flagged", s.get("safe_state_frames"), "frames"),
        ("Watchdog tripped", s.get("watchdog_tripped_frames"), "frames"),
        ("E-stop latched", s.get("estop_latched_frames"), "frames"),
        ("Sensor fault flagged", s.get("sensor_fault_frames"), "frames"),
        ("Rejected by the live validator", sum(int(v) for v in rejected.values()) if rejected else None,
         f"frames ({reasons})" if reasons else "frames"),
        ("Missed control deadlines", s.get("live_missed_deadlines"), "periods"),
    ]
    cells = [f"{label}: {format_number(v)}" + (f" {unit}" if v is not None else "") for label, v, unit in items]
    if s.get("truncated"):
        cells.append(f"Recording truncated: {s.get('truncation_reason') or 'yes'}")
    per_row = 3
    rows = [[_p(c, "small") for c in cells[i:i + per_row]] for i in range(0, len(cells), per_row)]
    rows[-1] += [""] * (per_row - len(rows[-1]))
    table = Table(rows, colWidths=[_W / per_row] * per_row, hAlign="LEFT")
    table.setStyle(TableStyle([("TOPPADDING", (0, 0), (-1, -1), 0.5), ("BOTTOMPADDING", (0, 0), (-1, -1), 0.5),
                               ("LEFTPADDING", (0, 0), (-1, -1), 3)]))
    return [_p("Safety counts", "h2"), table]


def _plots_section(facts: SessionFacts, summary: Mapping[str, Any], series: Mapping[str, Any] | None,
                   events: Sequence[dict], height: float) -> list:
    charts = _CHARTS.get(facts.device_kind, ())
    out = []
    effort = summary.get("effort") or {}
    for chart in charts:
        if facts.device_kind == "knee_exo" and chart.unit == "N·m" and effort.get("muscle_torque", True) is None:
            # A real device reports zeros for the muscle torque: do not plot a flat line as if it were measured.
            chart = _Chart(chart.title, chart.unit, tuple(t for t in chart.traces if t.channel != "muscle_torque_N_m"))
        out.append(_time_chart(chart, series or {}, summary, events, _W, height))
    emg = _emg_chart(summary, _W, height * 0.8)
    if emg is not None:
        out.append(emg)
    if not out:
        return []
    decimated = bool((series or {}).get("decimated"))
    if decimated:
        note = "Lines are the mean of each time bucket, shaded bands its minimum to maximum; "
    else:
        note = "Every sample is drawn; "
    note += "dashed horizontal lines are the planned range, dotted vertical lines the events."
    return [KeepTogether([_p("Plots", "h2"), out[0]]), *out[1:], _p(note, "small")]


def _event_detail(e: Mapping[str, Any]) -> str:
    d = dict(e.get("detail") or {})
    kind = e.get("kind")
    if kind == "gain_change":
        parts = []
        named = (("K_ad_N_per_m", "K_ad", "N/m"), ("C_ad_N_s_per_m", "C_ad", "N·s/m"), ("M_ad_kg", "M_ad", "kg"))
        for key, label, unit in named:
            if key in d:
                parts.append(f"{label} {format_number(d.pop(key))} {unit}")
        parts += [f"{k} {format_number(v)} {_unit_of(k)[0]}" for k, v in d.items()]
        return "new gains: " + ", ".join(parts)
    if kind == "start" and "period_s" in d:
        text = f"control period {format_number(float(d.pop('period_s')) * 1e3)} ms"
        return ", ".join([text, *(f"{k}: {v}" for k, v in d.items())])
    if "reason" in d:
        reason = str(d.pop("reason"))
        return ", ".join([reason, *(f"{k}: {v}" for k, v in d.items())])
    return ", ".join(f"{k}: {format_number(v) if isinstance(v, (int, float)) else v}" for k, v in d.items()) or "-"


def _events_section(events: Sequence[dict], max_rows: int) -> list:
    rows = [["Time [s]", "Event", "Detail"]]
    for e in events[:max_rows]:
        t_s = e.get("t_s")
        rows.append([f"{t_s:.2f}" if isinstance(t_s, (int, float)) and math.isfinite(t_s) else "n/a",
                     str(e.get("kind", "")), _event_detail(e)])
    out = [_p("Events", "h2")]
    if len(rows) == 1:
        out.append(_p("No events were recorded.", "small"))
        return out
    out.append(_table(rows, [20 * mm, 26 * mm, _W - 46 * mm]))
    if len(events) > max_rows:
        out.append(_p(f"{len(events) - max_rows} more events are not listed here; the recording's event list has them all.",
                      "small"))
    return out


def _notes_section(summary: Mapping[str, Any], max_notes: int) -> list:
    notes = [str(n) for n in summary.get("notes") or []]
    if not notes:
        return []
    shown = [_p(f"- {n}", "small") for n in notes[:max_notes]]
    if len(notes) > max_notes:
        shown.append(_p(f"- and {len(notes) - max_notes} more", "small"))
    return [_p("Notes", "h2"), *shown]


def _signature_section(facts: SessionFacts) -> list:
    rows = [
        [_p("Therapist", "cellb"), _p(facts.therapist_name or ""), "", ""],
        [_p("Date", "cellb"), "", _p("Signature", "cellb"), ""],
    ]
    table = Table(rows, colWidths=[24 * mm, 60 * mm, 24 * mm, _W - 108 * mm], rowHeights=[14, 26], hAlign="LEFT")
    table.setStyle(TableStyle([
        ("VALIGN", (0, 0), (-1, -1), "BOTTOM"),
        ("LINEBELOW", (1, 1), (1, 1), 0.6, colors.black),
        ("LINEBELOW", (3, 1), (3, 1), 0.6, colors.black),
    ]))
    return [KeepTogether([_p("Sign-off", "h2"), table])]


def _story(facts, summary, series, events, stability, *, compact: bool) -> list:
    chart_h = 118.0 if compact else 150.0
    story = [*_facts_section(facts, summary)]
    settings = _settings_rows(facts)
    if settings:
        story += [_p("Settings and gains", "h2"), _table([["Setting", "Value", "Unit"], *settings], [100 * mm, 45 * mm, 25 * mm])]
        if any(r[2] == _DIMENSIONLESS for r in settings):
            story.append(_p("Unit 1: dimensionless.", "small"))
        if any(e.get("kind") == "gain_change" for e in events):
            story.append(_p("The gains were changed during the session: these are the last ones; the stability table "
                            "and the events list each change.", "small"))
    story += _stability_section(stability)
    story += _metrics_section(summary)
    story += _rom_section(summary)
    story += _safety_section(summary)
    story += _plots_section(facts, summary, series, events, chart_h)
    story += [Spacer(1, 2)]
    story += _events_section(events, 10 if compact else 30)
    story += _notes_section(summary, 3 if compact else 8)
    story += _signature_section(facts)
    return story


def render_report(
    *,
    facts: SessionFacts,
    summary: Mapping[str, Any],
    series: Mapping[str, Any] | None = None,
    events: Sequence[Mapping[str, Any]] = (),
    stability: Sequence[Mapping[str, Any]] = (),
) -> bytes:
    """The session's report as PDF bytes (one to three A4 pages).

    Parameters
    ----------
    facts : SessionFacts
        Patient, therapist, device, mode, times and settings of the session.
    summary : mapping
        Its clinical summary (:func:`backend.review.clinical.clinical_summary`),
        as stored on the session's row.
    series : mapping, optional
        :meth:`backend.recording.reader.Recording.series` of the channels of
        :func:`plot_channels` (``t_s``, ``decimated``, ``channels`` with ``min``,
        ``max``, ``mean`` arrays in the recorded units). None: no plot data
        (each chart says so).
    events : sequence of mapping
        ``{"t_s", "kind", "detail"}`` on the same time axis as ``series``, as
        ``GET /api/sessions/{id}/recording/events`` serves them.
    stability : sequence of mapping
        The pneumatic gains' checks, in order (the start's, then each live
        change's): ``label``, ``K_ad_N_per_m``, ``C_ad_N_s_per_m``,
        ``M_ad_kg``, ``ok``, ``spectral_radius``, ``max_spectral_radius``,
        ``margin``, ``n_cases``, ``leg_source``; or ``error`` when the check
        could not be made. Empty for the other kinds.

    Returns
    -------
    bytes
        A PDF document.

    Raises
    ------
    RuntimeError
        Should even the compact layout run past :data:`MAX_PAGES` pages (it does not for any content the
        backend records: events and notes are capped).
    """
    events = [dict(e) for e in events]
    for compact in (False, True):
        buffer = BytesIO()
        pages: list[int] = []
        doc = SimpleDocTemplate(
            buffer, pagesize=A4, leftMargin=15 * mm, rightMargin=15 * mm, topMargin=15 * mm, bottomMargin=15 * mm,
            title=f"Session report {facts.session_id}", author="Rehab console", subject="Rehabilitation session report",
            creator="Rehab console",
        )
        doc.build(_story(facts, summary, series, events, stability, compact=compact),
                  canvasmaker=_numbered_canvas(facts, pages))
        if pages and pages[-1] <= MAX_PAGES:
            return buffer.getvalue()
    raise RuntimeError(f"the session report does not fit {MAX_PAGES} pages")
