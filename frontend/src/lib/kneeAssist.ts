// The knee exoskeleton's assistance in a therapist's words and the geometry of its
// feasible set (seed 000, eq. 36): labels with one-line explanations, movement speed
// next to a frequency, the live change's form checked and turned into its PATCH body,
// and the scales of the (α, β) plot. Pure.

import { parseNumber } from './sessionForm';
import type { SettingLabel } from './clinicalLabels';

/** The knee's settings: clinical label (its symbol kept, so engineers and the paper still match) and one line. */
export const KNEE_LABELS = {
  w_f_rad_s: {
    label: 'Assistance speed range w_f',
    hint: 'The fastest knee movement the help is designed for.',
  },
  delta: {
    label: 'Comfort bound δ',
    hint: 'How much the help may change the timing the patient feels; larger allows more help.',
  },
  assist_scale: {
    label: 'Assistance level',
    hint: '100 % is the help designed for this patient; 0 % lets the knee move on its own.',
  },
  alpha: { label: 'Resistance to bending α', hint: 'Below 1 the exoskeleton makes the knee stiffer to move.' },
  beta_s: { label: 'Resistance to speed β', hint: 'Below 0 it resists fast movement more than slow.' },
  frequency_rad_s: { label: 'Swing speed', hint: 'How fast the exoskeleton moves the relaxed knee.' },
  amplitude_deg: { label: 'Swing amplitude', hint: 'How far the knee bends either way from the middle angle.' },
  mean_deg: { label: 'Middle knee angle', hint: '0° is the straight knee; bending is positive.' },
} satisfies Record<string, SettingLabel>;

/** Cycles per second of an angular frequency; null for none. */
export function cyclesPerSecond(omegaRadPerS: number | null | undefined): number | null {
  if (typeof omegaRadPerS !== 'number' || !Number.isFinite(omegaRadPerS) || omegaRadPerS <= 0) return null;
  return omegaRadPerS / (2 * Math.PI);
}

function seconds(period: number): string {
  return period < 10 ? period.toFixed(1) : period.toFixed(0);
}

/** An angular frequency as movement speed: "1.6 cycles per second (one bend every 0.6 s)". */
export function movementSpeed(omegaRadPerS: number | null | undefined): string | null {
  const hz = cyclesPerSecond(omegaRadPerS);
  if (hz === null) return null;
  return `${hz < 1 ? hz.toFixed(2) : hz.toFixed(1)} cycles per second (one bend every ${seconds(1 / hz)} s)`;
}

export interface BandSpan {
  name: string;
  w_lo_rad_s: number;
  w_hi_rad_s: number;
}

const BAND_WORDS: Record<string, string> = { slow: 'Slow movements', normal: 'Normal-speed movements', fast: 'Fast movements' };

/** A band as the movements it covers: "Slow movements: one bend every 1.7 s or slower". */
export function bandTitle(band: BandSpan, isFirst: boolean, isLast: boolean): string {
  const words = BAND_WORDS[band.name] ?? (isFirst && isLast ? 'All movements' : `Band ${band.name}`);
  const fast = cyclesPerSecond(band.w_hi_rad_s);
  const slow = cyclesPerSecond(band.w_lo_rad_s);
  if (isFirst && fast !== null) return `${words}: one bend every ${seconds(1 / fast)} s or slower`;
  if (isLast && slow !== null) return `${words}: one bend every ${seconds(1 / slow)} s or faster`;
  if (slow !== null && fast !== null) return `${words}: one bend every ${seconds(1 / fast)}–${seconds(1 / slow)} s`;
  return words;
}

/** Gains scaled about the unassisted point (α = 1, β = 0): `1 + s (α − 1)`, `s β`. */
export function scaledGains(alpha: number, beta: number, scale: number): { alpha: number; beta: number } {
  return { alpha: 1 + scale * (alpha - 1), beta: scale * beta };
}

/** A scale as a whole percentage: 0.6 -> "60 %". */
export function percentOfScale(scale: number | null | undefined): string {
  return typeof scale === 'number' && Number.isFinite(scale) ? `${Math.round(scale * 100)} %` : '—';
}

// -- the live change --------------------------------------------------------------------

/** The body of `PATCH /api/sessions/{id}/gains` for a knee session. */
export interface AssistChange {
  assist_scale?: number;
  delta?: number;
}

export interface AssistFormErrors {
  level?: string;
  delta?: string;
  form?: string;
}

/** The schema's bounds (KneeAssistChange): a typo is caught here, eq. 36 is the server's. */
export const MAX_LEVEL_PCT = 200;
export const DELTA_RANGE = [0, 0.5] as const;

/**
 * Check the live form (assistance level in %, comfort bound) and build the change:
 * only what differs from the session's current settings is sent.
 */
export function validateAssistChange(
  levelText: string,
  deltaText: string,
  current: { assist_scale: number; delta: number },
): { errors: AssistFormErrors; change: AssistChange | null } {
  const errors: AssistFormErrors = {};
  const level = parseNumber(levelText);
  const delta = parseNumber(deltaText);
  if ('error' in level) errors.level = level.error;
  else if (level.value < 0 || level.value > MAX_LEVEL_PCT) errors.level = `Must be between 0 and ${MAX_LEVEL_PCT} %`;
  if ('error' in delta) errors.delta = delta.error;
  else if (delta.value <= DELTA_RANGE[0] || delta.value >= DELTA_RANGE[1]) errors.delta = 'Must be more than 0 and less than 0.5';
  if (errors.level || errors.delta || 'error' in level || 'error' in delta) return { errors, change: null };
  const change: AssistChange = {};
  const scale = Math.round(level.value * 100) / 10000; // whole hundredths of a percent
  if (Math.abs(scale - current.assist_scale) > 1e-9) change.assist_scale = scale;
  if (Math.abs(delta.value - current.delta) > 1e-12) change.delta = delta.value;
  if (change.assist_scale === undefined && change.delta === undefined) {
    return { errors: { form: 'These are the settings in use already' }, change: null };
  }
  return { errors, change };
}

/** The nearest feasible setting a refused change is answered with (the 422's `nearest_feasible`), if any. */
export function nearestFeasible(body: unknown): { assist_scale: number; delta: number } | null {
  if (body === null || typeof body !== 'object' || !('nearest_feasible' in body)) return null;
  const n = (body as { nearest_feasible: unknown }).nearest_feasible;
  if (n === null || typeof n !== 'object') return null;
  const { assist_scale, delta } = n as { assist_scale?: unknown; delta?: unknown };
  return typeof assist_scale === 'number' && typeof delta === 'number' ? { assist_scale, delta } : null;
}

// -- the plot ---------------------------------------------------------------------------

export interface Point {
  alpha: number;
  beta: number;
}

export interface PlotFrame {
  width: number;
  height: number;
  /** Pixel of a gain; β grows upwards. */
  x: (alpha: number) => number;
  y: (beta: number) => number;
  alphaRange: [number, number];
  betaRange: [number, number];
}

/** Scales that show the boundary and every marked point with a margin (`pad` of the span each side). */
export function plotFrame(
  boundary: { alpha: number[]; beta: number[] },
  points: Point[],
  width: number,
  height: number,
  margin = 12,
  pad = 0.08,
): PlotFrame {
  const as = [...boundary.alpha, ...points.map((p) => p.alpha)].filter(Number.isFinite);
  const bs = [...boundary.beta, ...points.map((p) => p.beta)].filter(Number.isFinite);
  const range = (v: number[]): [number, number] => {
    if (v.length === 0) return [-1, 1];
    let lo = Math.min(...v);
    let hi = Math.max(...v);
    const span = hi - lo || Math.max(Math.abs(hi), 1e-6);
    lo -= pad * span;
    hi += pad * span;
    return [lo, hi];
  };
  const alphaRange = range(as);
  const betaRange = range(bs);
  const x = (a: number) => margin + ((a - alphaRange[0]) / (alphaRange[1] - alphaRange[0])) * (width - 2 * margin);
  const y = (b: number) => height - margin - ((b - betaRange[0]) / (betaRange[1] - betaRange[0])) * (height - 2 * margin);
  return { width, height, x, y, alphaRange, betaRange };
}

/** Whether the schedule's path moves at all (a single band's is one point: nothing to draw). */
export function pathMoves(path: { alpha: number[]; beta: number[] }, relTol = 1e-9): boolean {
  const spread = (v: number[]) => (v.length ? Math.max(...v) - Math.min(...v) : 0);
  const scale = (v: number[]) => Math.max(1e-12, ...v.map(Math.abs));
  return spread(path.alpha) > relTol * scale(path.alpha) || spread(path.beta) > relTol * scale(path.beta);
}

/** SVG `points` of a polyline or polygon through gains (non-finite ones skipped). */
export function svgPoints(frame: PlotFrame, alpha: number[], beta: number[]): string {
  const out: string[] = [];
  for (let i = 0; i < Math.min(alpha.length, beta.length); i++) {
    const a = alpha[i]!;
    const b = beta[i]!;
    if (!Number.isFinite(a) || !Number.isFinite(b)) continue;
    out.push(`${frame.x(a).toFixed(1)},${frame.y(b).toFixed(1)}`);
  }
  return out.join(' ');
}
