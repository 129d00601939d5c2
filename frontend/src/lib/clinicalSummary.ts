// The clinical summary and the progress rows in a therapist's words: labels, units,
// which numbers each device kind shows first, and which recorded channels a
// clinician looks at (the rest stay behind "Engineering details").
// The numbers come from backend/review/clinical.py; names end in their unit.

export type DeviceKind = 'pneumatic' | 'knee_exo' | 'cable';

export interface RomJoint {
  unit: string;
  reached_min_deg?: number | null;
  reached_max_deg?: number | null;
  reached_span_deg?: number | null;
  planned_min_deg?: number | null;
  planned_max_deg?: number | null;
  planned_source?: string | null;
  span_of_planned_pct?: number | null;
  // The rig's stroke, in mm.
  reached_min_mm?: number | null;
  reached_max_mm?: number | null;
  reached_span_mm?: number | null;
  planned_min_mm?: number | null;
  planned_max_mm?: number | null;
}

export interface ClinicalSummary {
  version: number;
  session_id: string;
  device_kind: DeviceKind | string;
  mode: string | null;
  duration_s: number | null;
  range_of_motion: Record<string, RomJoint | null>;
  headline: Record<string, number | null>;
  emg: {
    unit: string;
    channels: Record<string, { rms_V: number | null; rms_pct_mvc?: number | null }>;
    /** The reference contraction the %MVC figures are of (only with emg_normalisation 'mvc'). */
    reference?: { id: number; recorded_at: string | null; session_id: string | null; window_s?: number | null };
  } | null;
  /** 'mvc': EMG also in %MVC of the patient's reference; 'none': volts only; null: no EMG for the kind. */
  emg_normalisation: string | null;
  events: Record<string, number>;
  notes: string[];
}

export interface ProgressRow {
  session_id: string;
  started_at: string;
  stopped_at: string | null;
  device_kind: string;
  device_id: string;
  mode: string;
  state: string;
  metrics: Record<string, number | null> | null;
  summary_error: string | null;
}

export interface Metric {
  key: string;
  label: string;
  unit: string;
  digits: number;
  /** Volts are shown in µV. */
  scale?: number;
}

const m = (key: string, label: string, unit: string, digits: number, scale?: number): Metric => ({
  key,
  label,
  unit,
  digits,
  scale,
});

/** The figures each kind shows first, in order (keys of the summary's headline). */
export const HEADLINE_METRICS: Record<DeviceKind, Metric[]> = {
  pneumatic: [
    m('duration_s', 'Duration', 's', 1),
    m('stroke_span_mm', 'Movement range reached', 'mm', 1),
    m('stroke_span_of_planned_pct', 'Share of the planned movement', '%', 0),
    m('peak_interaction_force_N', 'Peak force on the leg', 'N', 0),
    m('mean_abs_interaction_force_N', 'Mean force on the leg', 'N', 0),
    m('tracking_error_rms_mm', 'Tracking error (RMS)', 'mm', 1),
  ],
  knee_exo: [
    m('duration_s', 'Duration', 's', 1),
    m('knee_span_deg', 'Knee range reached', '°', 1),
    m('knee_span_of_planned_pct', 'Share of the planned range', '%', 0),
    m('assistance_share_pct', 'Assistance share (device / all knee torque)', '%', 0),
    m('peak_exo_torque_N_m', 'Peak assistance torque', 'N·m', 1),
    m('mean_abs_exo_torque_N_m', 'Mean assistance torque', 'N·m', 1),
    m('peak_muscle_torque_N_m', 'Peak muscle torque', 'N·m', 1),
    m('knee_tracking_error_rms_deg', 'Knee tracking error (RMS)', '°', 1),
  ],
  cable: [
    m('duration_s', 'Duration', 's', 1),
    m('hip_span_deg', 'Hip range reached', '°', 1),
    m('knee_span_deg', 'Knee range reached', '°', 1),
    m('opposition_share_pct', 'Resistance against the patient', '%', 1),
    m('peak_patient_torque_hip_N_m', 'Peak patient torque, hip', 'N·m', 1),
    m('peak_patient_torque_knee_N_m', 'Peak patient torque, knee', 'N·m', 1),
    m('peak_cable_torque_hip_N_m', 'Peak cable torque, hip', 'N·m', 1),
    m('peak_cable_torque_knee_N_m', 'Peak cable torque, knee', 'N·m', 1),
    m('peak_cable_tension_N', 'Peak cable tension', 'N', 0),
  ],
};

/** What the Progress page plots per kind (a subset of the headline, the ones that track improvement). */
export const PROGRESS_METRICS: Record<DeviceKind, string[]> = {
  pneumatic: ['stroke_span_mm', 'peak_interaction_force_N', 'tracking_error_rms_mm'],
  knee_exo: ['knee_span_deg', 'assistance_share_pct', 'peak_muscle_torque_N_m'],
  cable: ['knee_span_deg', 'hip_span_deg', 'peak_patient_torque_knee_N_m', 'opposition_share_pct'],
};

/** The recorded channels a clinician reads first, per kind; the rest are for engineers. */
export const KEY_CHANNELS: Record<DeviceKind, string[]> = {
  pneumatic: ['x_m', 'force_N'],
  knee_exo: ['knee_angle_rad', 'sea_torque_N_m', 'muscle_torque_N_m'],
  cable: ['theta_hip_rad', 'theta_knee_rad', 'tau_net_hip_Nm', 'tau_net_knee_Nm'],
};

export const KIND_LABEL: Record<DeviceKind, string> = {
  pneumatic: 'Pneumatic leg rig',
  knee_exo: 'Knee exoskeleton',
  cable: 'Cable leg robot',
};

export function isKind(kind: string): kind is DeviceKind {
  return kind in HEADLINE_METRICS;
}

export function metricFor(kind: DeviceKind, key: string): Metric {
  return (
    HEADLINE_METRICS[kind].find((x) => x.key === key) ?? {
      key,
      label: key,
      unit: '',
      digits: 2,
    }
  );
}

/** A metric's value as shown ("—" when the figure does not apply). */
export function formatMetric(value: number | null | undefined, metric: Metric): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return '—';
  return (value * (metric.scale ?? 1)).toFixed(metric.digits);
}

export interface SummaryRow {
  key: string;
  label: string;
  value: string;
  unit: string;
}

/**
 * The headline rows of one summary, in the kind's order, then EMG per muscle:
 * in %MVC when the summary is normalised by a reference contraction, else in µV
 * (the card then shows the no-MVC notice).
 */
export function summaryRows(summary: ClinicalSummary): SummaryRow[] {
  const kind = summary.device_kind;
  if (!isKind(kind)) return [];
  const rows: SummaryRow[] = HEADLINE_METRICS[kind].map((metric) => ({
    key: metric.key,
    label: metric.label,
    value: formatMetric(summary.headline[metric.key], metric),
    unit: metric.unit,
  }));
  const mvc = summary.emg_normalisation === 'mvc';
  for (const [muscle, values] of Object.entries(summary.emg?.channels ?? {})) {
    const label = `EMG ${muscle.replace(/_/g, ' ')} (RMS)`;
    if (mvc && values.rms_pct_mvc !== undefined) {
      const metric = m(`emg_${muscle}_rms_pct_mvc`, label, '%MVC', 0);
      rows.push({ key: metric.key, label, value: formatMetric(values.rms_pct_mvc, metric), unit: metric.unit });
      continue;
    }
    const metric = m(`emg_${muscle}_rms_V`, label, 'µV', 1, 1e6);
    rows.push({ key: metric.key, label: metric.label, value: formatMetric(values.rms_V, metric), unit: metric.unit });
  }
  return rows;
}

export interface RomRow {
  joint: string;
  unit: string;
  reached: string;
  planned: string;
  share: string;
}

function span(lo: number | null | undefined, hi: number | null | undefined, digits: number): string {
  if (lo === null || lo === undefined || hi === null || hi === undefined) return '—';
  return `${lo.toFixed(digits)} to ${hi.toFixed(digits)}`;
}

/** Range of motion per joint: reached against planned (the rig's stroke in mm). */
export function romRows(summary: ClinicalSummary): RomRow[] {
  return Object.entries(summary.range_of_motion ?? {})
    .filter((entry): entry is [string, RomJoint] => entry[1] !== null)
    .map(([joint, r]) => {
      const mm = r.unit === 'mm';
      return {
        joint,
        unit: mm ? 'mm' : '°',
        reached: mm ? span(r.reached_min_mm, r.reached_max_mm, 1) : span(r.reached_min_deg, r.reached_max_deg, 1),
        planned: mm ? span(r.planned_min_mm, r.planned_max_mm, 1) : span(r.planned_min_deg, r.planned_max_deg, 1),
        share: r.span_of_planned_pct === null || r.span_of_planned_pct === undefined ? '—' : r.span_of_planned_pct.toFixed(0),
      };
    });
}

/** Progress rows grouped by device kind, oldest first (as the API gives them). */
export function progressByKind(rows: ProgressRow[]): Partial<Record<DeviceKind, ProgressRow[]>> {
  const out: Partial<Record<DeviceKind, ProgressRow[]>> = {};
  for (const row of rows) {
    if (!isKind(row.device_kind)) continue;
    (out[row.device_kind] ??= []).push(row);
  }
  return out;
}

/** One metric over the sessions of a kind: x in Unix seconds, y (null: no figure). */
export function metricSeries(rows: ProgressRow[], key: string): [number[], (number | null)[]] {
  const xs: number[] = [];
  const ys: (number | null)[] = [];
  for (const row of rows) {
    xs.push(Date.parse(row.started_at) / 1000);
    const v = row.metrics?.[key];
    ys.push(v === undefined || v === null || !Number.isFinite(v) ? null : v);
  }
  return [xs, ys];
}

// -- EMG over the visits ----------------------------------------------------------------

/** How the Progress page's EMG is scaled: of each session's reference contraction, or not at all. */
export type EmgBasis = 'mvc' | 'volts';

export interface EmgProgress {
  basis: EmgBasis;
  /** The axis unit: '%MVC' or 'µV'. */
  unit: string;
  xs: number[];
  /** Per muscle, the RMS of each session (null: no figure in this unit, or a reference trial). */
  lines: { muscle: string; label: string; values: (number | null)[] }[];
  /** In %MVC: sessions with EMG in volts only (recorded before the patient's first reference). */
  withoutReference: number;
  /** Reference trials among the sessions (their x stays, so the dates line up with the kind's other charts). */
  trials: number;
}

const EMG_V_KEY = /^emg_(.+)_rms_V$/;
// The paper's muscles first, then any other in name order.
const MUSCLE_ORDER = ['rectus_femoris', 'vastus_medialis', 'vastus_lateralis'];

function finite(v: number | null | undefined): v is number {
  return typeof v === 'number' && Number.isFinite(v);
}

/** The mode of a reference contraction trial's own session (backend/emg/reference_service.py). */
export const REFERENCE_TRIAL_MODE = 'emg-reference';

/**
 * The knee sessions' EMG RMS per muscle over the visits: in %MVC when any session
 * has a reference contraction before it (those without one leave gaps), else in
 * µV. The reference trials themselves are gaps: a maximal contraction is the
 * scale, not a visit's effort. Null when no other session has an EMG figure.
 */
export function emgProgress(allRows: readonly ProgressRow[]): EmgProgress | null {
  const isTrial = (r: ProgressRow) => r.mode === REFERENCE_TRIAL_MODE;
  const rows = allRows.filter((r) => !isTrial(r));
  const names = new Set<string>();
  for (const row of rows) {
    for (const key of Object.keys(row.metrics ?? {})) {
      const match = EMG_V_KEY.exec(key);
      if (match) names.add(match[1]!);
    }
  }
  const muscles = [...MUSCLE_ORDER.filter((n) => names.has(n)), ...[...names].filter((n) => !MUSCLE_ORDER.includes(n)).sort()];
  const pct = (row: ProgressRow, m: string) => row.metrics?.[`emg_${m}_rms_pct_mvc`];
  const volts = (row: ProgressRow, m: string) => row.metrics?.[`emg_${m}_rms_V`];
  const hasVolts = rows.some((r) => muscles.some((m) => finite(volts(r, m))));
  const hasPct = rows.some((r) => muscles.some((m) => finite(pct(r, m))));
  if (!hasVolts && !hasPct) return null;
  const basis: EmgBasis = hasPct ? 'mvc' : 'volts';
  const value = (row: ProgressRow, m: string): number | null => {
    if (isTrial(row)) return null;
    const v = basis === 'mvc' ? pct(row, m) : volts(row, m);
    return finite(v) ? (basis === 'mvc' ? v : v * 1e6) : null;
  };
  return {
    basis,
    unit: basis === 'mvc' ? '%MVC' : 'µV',
    xs: allRows.map((r) => Date.parse(r.started_at) / 1000),
    lines: muscles.map((m) => ({ muscle: m, label: m.replace(/_/g, ' '), values: allRows.map((r) => value(r, m)) })),
    withoutReference:
      basis === 'mvc'
        ? rows.filter((r) => muscles.some((m) => finite(volts(r, m))) && !muscles.some((m) => finite(pct(r, m)))).length
        : 0,
    trials: allRows.length - rows.length,
  };
}
