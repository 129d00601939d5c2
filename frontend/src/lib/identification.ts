// Pure helpers of the identification page: parameter metadata, intervals,
// client-side checks of records and run settings, history series, progress text.
import type { Identification, ParameterEstimate, ParameterName, RunProgress, Traces } from '../api/identification';
import { parseInstant } from './format';

export interface ParameterMeta {
  name: ParameterName;
  /** What it is, for the table. */
  label: string;
  unit: string;
}

const JOINTS = ['hip', 'knee', 'ankle'] as const;
const SEGMENTS = ['thigh', 'shank', 'foot'] as const;

/** K1..K3, C1..C3, J1..J3 in display order, with readable units. */
export const PARAMETERS: ParameterMeta[] = [
  ...JOINTS.map((j, i) => ({ name: `K${i + 1}` as ParameterName, label: `${j} stiffness`, unit: 'N·m/rad' })),
  ...JOINTS.map((j, i) => ({ name: `C${i + 1}` as ParameterName, label: `${j} damping`, unit: 'N·m·s/rad' })),
  ...SEGMENTS.map((s, i) => ({ name: `J${i + 1}` as ParameterName, label: `${s} inertia`, unit: 'kg·m²' })),
];

/** The columns every record needs (any order; more are ignored), as the server reads them. */
export const RECORD_COLUMNS = ['t_s', 'force_N', 'displacement_m'] as const;
/** Fewest data rows the server accepts (0.2 s at 1 kHz). */
export const MIN_RECORD_ROWS = 200;
/** The run's record length bounds (the server's). */
export const MIN_DURATION_S = 2;
export const MAX_DURATION_S = 60;

/** `value ± k·std`, or null when there is no finite standard error. */
export function interval(p: ParameterEstimate, k = 2): { lo: number; hi: number } | null {
  if (p.std === null || !Number.isFinite(p.std)) return null;
  return { lo: p.value - k * p.std, hi: p.value + k * p.std };
}

/** Scales of the parameter table's error bars: relative half-widths. */
export const BAR_SCALES = [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0];

/** The smallest bar scale that holds `[lo, hi]` around `value` (1, i.e. ±100 %, when none or unknown). */
export function barScale(value: number, lo: number | null, hi: number | null): number {
  if (lo === null || hi === null || value === 0) return 1.0;
  const half = Math.max(Math.abs(hi / value - 1), Math.abs(lo / value - 1));
  return BAR_SCALES.find((s) => half <= s * (1 + 1e-9)) ?? 1.0;
}

/** A number with `digits` significant digits, without exponent for everyday magnitudes; '—' when missing. */
export function sig(value: number | null | undefined, digits = 3): string {
  if (typeof value !== 'number' || !Number.isFinite(value)) return '—';
  if (value === 0) return '0';
  const abs = Math.abs(value);
  if (abs >= 1e-3 && abs < 1e6) {
    const decimals = Math.max(0, digits - 1 - Math.floor(Math.log10(abs)));
    return value.toFixed(decimals);
  }
  return value.toExponential(digits - 1);
}

/** A ratio as a percentage ('12 %'); '—' when missing. */
export function percent(ratio: number | null | undefined, digits = 0): string {
  if (typeof ratio !== 'number' || !Number.isFinite(ratio)) return '—';
  return `${(ratio * 100).toFixed(digits)} %`;
}

export type CsvCheck = { ok: true; rows: number } | { ok: false; error: string };

/**
 * The checks the browser can do before sending a record: a header with the
 * three columns, and enough data rows. Numbers, NaN, time order and the safe
 * displacement limit are the server's to check (its 422 names the row).
 */
export function checkRecordCsv(text: string): CsvCheck {
  const lines = text.split(/\r?\n/);
  const first = lines.findIndex((l) => l.trim() !== '');
  if (first < 0) return { ok: false, error: `empty file (need the header ${RECORD_COLUMNS.join(',')})` };
  const header = (lines[first] ?? '').split(',').map((h) => h.trim());
  const missing = RECORD_COLUMNS.filter((c) => !header.includes(c));
  if (missing.length) {
    return { ok: false, error: `missing column(s) ${missing.join(', ')} (need ${RECORD_COLUMNS.join(',')})` };
  }
  const rows = lines.slice(first + 1).filter((l) => l.trim() !== '').length;
  if (rows < MIN_RECORD_ROWS) return { ok: false, error: `${rows} data rows; need at least ${MIN_RECORD_ROWS}` };
  return { ok: true, rows };
}

export type Parsed<T> = { ok: true; value: T } | { ok: false; error: string };

/**
 * The run's configurations from the form: empty (or "auto") = start in 2 and
 * follow the suggestions; else Table 1 numbers separated by commas or spaces.
 */
export function parseConfigurations(text: string): Parsed<string[] | undefined> {
  const t = text.trim();
  if (t === '' || t.toLowerCase() === 'auto') return { ok: true, value: undefined };
  const items = t.split(/[\s,]+/).filter(Boolean);
  const bad = items.find((c) => !/^[1-4]$/.test(c));
  if (bad !== undefined) return { ok: false, error: `"${bad}" is not a configuration of Table 1 (1–4)` };
  if (items.length > 8) return { ok: false, error: 'at most 8 records per run' };
  return { ok: true, value: items };
}

/** The record length from the form [s]. */
export function parseDuration(text: string): Parsed<number> {
  const v = Number(text.trim());
  if (text.trim() === '' || !Number.isFinite(v)) return { ok: false, error: 'enter a number of seconds' };
  if (v < MIN_DURATION_S || v > MAX_DURATION_S) {
    return { ok: false, error: `between ${MIN_DURATION_S} and ${MAX_DURATION_S} s (the paper records 20 s)` };
  }
  return { ok: true, value: v };
}

/** Measured minus predicted displacement, per sample [m]. */
export function residual(traces: Traces): number[] {
  const n = Math.min(traces.measured_m.length, traces.predicted_m.length);
  const out = new Array<number>(n);
  for (let i = 0; i < n; i++) out[i] = (traces.measured_m[i] ?? 0) - (traces.predicted_m[i] ?? 0);
  return out;
}

export interface HistoryPoint {
  id: number;
  /** ms since epoch. */
  at: number;
  value: number;
  lo: number | null;
  hi: number | null;
  identifiable: boolean;
}

/** One parameter across the finished identifications, oldest first (± 2σ). */
export function historyPoints(rows: Identification[], name: ParameterName): HistoryPoint[] {
  const out: HistoryPoint[] = [];
  for (const row of rows) {
    const p = row.status === 'done' ? row.result?.parameters?.[name] : undefined;
    if (!p || !Number.isFinite(p.value)) continue;
    const iv = interval(p);
    out.push({ id: row.id, at: parseInstant(row.created_at).getTime(), value: p.value, lo: iv?.lo ?? null,
      hi: iv?.hi ?? null, identifiable: p.identifiable });
  }
  return out.sort((a, b) => a.at - b.at || a.id - b.id);
}

/** y range covering every point and bar, padded; always includes zero for positive parameters. */
export function historyRange(points: HistoryPoint[]): [number, number] {
  if (!points.length) return [0, 1];
  let lo = 0;
  let hi = -Infinity;
  for (const p of points) {
    lo = Math.min(lo, p.lo ?? p.value, p.value);
    hi = Math.max(hi, p.hi ?? p.value, p.value);
  }
  if (!(hi > lo)) hi = lo + 1;
  return [lo, hi + 0.08 * (hi - lo)];
}

const STAGE: Record<RunProgress['stage'], string> = {
  queued: 'waiting for a computation worker',
  'confirm-pose': 'waiting for the leg to be set and confirmed',
  'setting-up': 'setting up the configuration',
  exciting: 'exciting and recording',
  fitting: 'fitting all records so far',
  done: 'done',
};

/** "Record 2 of 4 · configuration 1 · exciting and recording (40 %)". */
export function progressText(p: RunProgress): string {
  if (p.stage === 'queued') return `Queued: ${STAGE.queued}`;
  if (p.stage === 'done') return `All ${p.records} records fitted`;
  const where = `Record ${p.record} of ${p.records} · configuration ${p.configuration ?? '—'}`;
  return `${where} · ${STAGE[p.stage]} (${Math.round(p.fraction * 100)} %)`;
}
