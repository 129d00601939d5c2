// Numbers of the knee exoskeleton's pages (design tables, EMG summaries and the
// Table 3 comparison) formatted with their units. Pure.

/** Fixed decimals, '—' for null / NaN / undefined. */
export function num(value: number | null | undefined, digits: number): string {
  if (typeof value !== 'number' || !Number.isFinite(value)) return '—';
  const text = value.toFixed(digits);
  return /^-0(\.0*)?$/.test(text) ? text.slice(1) : text;
}

/** Volts shown as millivolts, e.g. 0.000312 V -> "0.312". */
export function millivolts(volts: number | null | undefined, digits = 3): string {
  return num(typeof volts === 'number' ? volts * 1000 : volts, digits);
}

/** A ratio (0.25) as a percentage ("25.0 %"). */
export function percentOfRatio(ratio: number | null | undefined, digits = 1): string {
  const t = num(typeof ratio === 'number' ? ratio * 100 : ratio, digits);
  return t === '—' ? t : `${t} %`;
}

/** A reduction already in percent, signed: "−12.3 %" is an increase shown as a negative reduction. */
export function reductionPct(pct: number | null | undefined, digits = 1): string {
  const t = num(pct, digits);
  return t === '—' ? t : `${t.replace('-', '−')} %`;
}

/** Gains of eq. 34 read to their useful resolution (they sit within 1e-3 of 1 and 0). */
export function gain(value: number | null | undefined): string {
  return num(value, 5);
}

/** |Y| [rad/(N·m)] in dB. Non-positive or missing values give null (a gap). */
export function toDb(magnitude: number | null | undefined): number | null {
  return typeof magnitude === 'number' && magnitude > 0 && Number.isFinite(magnitude) ? 20 * Math.log10(magnitude) : null;
}

export const RAD_TO_DEG = 180 / Math.PI;

/** A knee-angle field shown in degrees. */
export function degreesOf(rad: number | null | undefined, digits = 1): string {
  return num(typeof rad === 'number' ? rad * RAD_TO_DEG : rad, digits);
}

/** One row of the Table 3 comparison: what each column shows. */
export interface CompareRowView {
  channel: string;
  metric: string;
  unit: string;
  unassisted: string;
  assisted: string;
  reduction: string;
}

export interface CompareRow {
  channel: string;
  unassisted_rms: number;
  assisted_rms: number;
  rms_reduction_pct: number;
  unassisted_peak_envelope: number;
  assisted_peak_envelope: number;
  peak_envelope_reduction_pct: number;
  unassisted_mean_envelope: number;
  assisted_mean_envelope: number;
  mean_envelope_reduction_pct: number;
  unassisted_max: number;
  assisted_max: number;
  unassisted_min: number;
  assisted_min: number;
}

function reductionOf(u: number, a: number): number {
  return u !== 0 ? (100 * (Math.abs(u) - Math.abs(a))) / Math.abs(u) : 0;
}

/**
 * The comparison as rows of the paper's Table 3 shape: per channel, the
 * extremes (max and min amplitude, Table 3's own quantities), RMS, peak and
 * mean envelope, each unassisted, assisted [mV] and the reduction [%].
 */
export function compareRows(rows: readonly CompareRow[], label: (channel: string) => string = (c) => c): CompareRowView[] {
  const out: CompareRowView[] = [];
  for (const r of rows) {
    const ch = label(r.channel);
    const line = (metric: string, u: number, a: number, pct: number) =>
      out.push({ channel: ch, metric, unit: 'mV', unassisted: millivolts(u), assisted: millivolts(a), reduction: reductionPct(pct) });
    line('max amplitude', r.unassisted_max, r.assisted_max, reductionOf(r.unassisted_max, r.assisted_max));
    line('min amplitude', r.unassisted_min, r.assisted_min, reductionOf(r.unassisted_min, r.assisted_min));
    line('RMS', r.unassisted_rms, r.assisted_rms, r.rms_reduction_pct);
    line('peak envelope', r.unassisted_peak_envelope, r.assisted_peak_envelope, r.peak_envelope_reduction_pct);
    line('mean envelope', r.unassisted_mean_envelope, r.assisted_mean_envelope, r.mean_envelope_reduction_pct);
  }
  return out;
}

/** A session's settings in one line: the pneumatic rig's gains, or the knee exoskeleton's per mode. */
export function settingsSummary(s: {
  mode: string;
  device_kind?: string;
  gains: { K_ad_N_per_m: number; C_ad_N_s_per_m: number; M_ad_kg: number } | null;
  assist?: {
    w_f_rad_s: number;
    delta: number;
    assist_scale?: number;
    alpha: number;
    beta_s: number;
    frequency_rad_s: number;
    amplitude_rad: number;
    mean_rad: number;
  } | null;
}): string {
  const a = s.assist;
  if ((s.device_kind ?? 'pneumatic') === 'pneumatic' || !a) {
    const g = s.gains;
    return g ? `K ${g.K_ad_N_per_m} N/m · C ${g.C_ad_N_s_per_m} N·s/m · M ${g.M_ad_kg} kg` : '—';
  }
  if (s.mode === 'active-assisted') {
    // The level only when it is not the design's own (a live change or a gentler start).
    const level = a.assist_scale !== undefined && a.assist_scale !== 1 ? ` · assistance ${Math.round(a.assist_scale * 100)} %` : '';
    return `fuzzy OFAC over 0–${num(a.w_f_rad_s, 1)} rad/s · δ ${num(a.delta, 2)}${level}`;
  }
  if (s.mode === 'active-resistive') return `α ${num(a.alpha, 4)} · β ${num(a.beta_s, 4)} s`;
  return `${num(a.frequency_rad_s, 2)} rad/s · ±${degreesOf(a.amplitude_rad)}° about ${degreesOf(a.mean_rad)}°`;
}
