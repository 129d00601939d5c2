// Pure helpers of the stability-region views: scales, colours, grid lookups,
// clamping to the robust region, boundary polylines. No DOM, no React.
import type { Axis, Crossing, StabilityMap } from '../../api/stability';

/** A 1-D mapping between values and pixels. */
export interface Scale {
  toPx(value: number): number;
  fromPx(px: number): number;
}

/** Logarithmic scale: `lo` at `px0`, `hi` at `px1` (lo, hi > 0). */
export function logScale(lo: number, hi: number, px0: number, px1: number): Scale {
  const a = Math.log(lo);
  const span = Math.log(hi) - a;
  return {
    toPx: (v) => px0 + ((Math.log(v) - a) / span) * (px1 - px0),
    fromPx: (px) => Math.exp(a + ((px - px0) / (px1 - px0)) * span),
  };
}

/** Linear scale: `lo` at `px0`, `hi` at `px1`. */
export function linScale(lo: number, hi: number, px0: number, px1: number): Scale {
  return {
    toPx: (v) => px0 + ((v - lo) / (hi - lo)) * (px1 - px0),
    fromPx: (px) => lo + ((px - px0) / (px1 - px0)) * (hi - lo),
  };
}

/** Short engineering label: 950 → "950", 1500 → "1.5k", 2e5 → "200k", 1e6 → "1M". */
export function shortNumber(v: number): string {
  const abs = Math.abs(v);
  const trim = (x: number) => String(Number(x.toPrecision(3)));
  if (abs >= 1e6) return `${trim(v / 1e6)}M`;
  if (abs >= 1e3) return `${trim(v / 1e3)}k`;
  return trim(v);
}

/** Ticks of a log axis: every decade, with 2 and 5 when there are few decades. */
export function logTicks(lo: number, hi: number): { value: number; major: boolean }[] {
  const out: { value: number; major: boolean }[] = [];
  const d0 = Math.floor(Math.log10(lo));
  const d1 = Math.ceil(Math.log10(hi));
  const few = d1 - d0 <= 3;
  for (let d = d0; d <= d1; d++) {
    for (const m of few ? [1, 2, 5] : [1]) {
      const v = m * 10 ** d;
      if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) out.push({ value: v, major: m === 1 });
    }
  }
  return out;
}

/** About `count` round ticks of a linear axis. */
export function linTicks(lo: number, hi: number, count = 6): number[] {
  const raw = (hi - lo) / Math.max(1, count);
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) ?? raw;
  const out: number[] = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Number(v.toPrecision(12)));
  return out;
}

/** Three significant digits, as typed into a field: 5012.3 → "5010", 14.637 → "14.6". */
export function roundGain(v: number): number {
  if (v === 0 || !Number.isFinite(v)) return v;
  return Number(v.toPrecision(3));
}

export type Rgb = [number, number, number];

function mix(a: Rgb, b: Rgb, t: number): Rgb {
  const u = Math.min(1, Math.max(0, t));
  return [0, 1, 2].map((i) => Math.round(a[i]! + (b[i]! - a[i]!) * u)) as Rgb;
}

const DEEP_STABLE: Rgb = [14, 92, 122]; // lots of margin
const LIGHT_STABLE: Rgb = [200, 232, 238]; // little margin
const MARGINAL: Rgb = [240, 165, 0]; // stable, but above the allowed radius
const LIGHT_UNSTABLE: Rgb = [244, 170, 165];
const DEEP_UNSTABLE: Rgb = [120, 10, 16];

/**
 * Colour of a spectral radius. Stable below `limit`: blue, darker with more
 * margin (radius 0.7 and below darkest). Between `limit` and 1: amber. Unstable:
 * red, darker the faster it diverges (log scale up to radius 3).
 * The map also says it in words (legend, margin readout), never colour alone.
 */
export function radiusColor(rho: number, limit = 0.98): Rgb {
  if (!Number.isFinite(rho)) return DEEP_UNSTABLE;
  if (rho < limit) return mix(DEEP_STABLE, LIGHT_STABLE, (rho - 0.7) / (limit - 0.7));
  if (rho < 1) return MARGINAL;
  return mix(LIGHT_UNSTABLE, DEEP_UNSTABLE, Math.log(rho) / Math.log(3));
}

/** Fractional grid coordinates of (K, C): `j` along kad (log), `i` along cad (linear); null outside. */
export function gridPosition(map: Pick<StabilityMap, 'kad' | 'cad'>, K: number, C: number): { i: number; j: number } | null {
  const nk = map.kad.length;
  const nc = map.cad.length;
  if (nk < 2 || nc < 2 || !(K > 0) || !Number.isFinite(C)) return null;
  const k0 = Math.log(map.kad[0]!);
  const k1 = Math.log(map.kad[nk - 1]!);
  const c0 = map.cad[0]!;
  const c1 = map.cad[nc - 1]!;
  const j = ((Math.log(K) - k0) / (k1 - k0)) * (nk - 1);
  const i = ((C - c0) / (c1 - c0)) * (nc - 1);
  const eps = 1e-9;
  if (j < -eps || j > nk - 1 + eps || i < -eps || i > nc - 1 + eps) return null;
  return { i: Math.min(nc - 1, Math.max(0, i)), j: Math.min(nk - 1, Math.max(0, j)) };
}

/** Bilinear interpolation of the nominal spectral radius at (K, C); null outside the map. */
export function interpolateRadius(map: Pick<StabilityMap, 'kad' | 'cad' | 'spectral_radius'>, K: number, C: number): number | null {
  const pos = gridPosition(map, K, C);
  if (!pos) return null;
  const i0 = Math.min(Math.floor(pos.i), map.cad.length - 2);
  const j0 = Math.min(Math.floor(pos.j), map.kad.length - 2);
  const di = pos.i - i0;
  const dj = pos.j - j0;
  const r = map.spectral_radius;
  const v00 = r[i0]![j0]!;
  const v01 = r[i0]![j0 + 1]!;
  const v10 = r[i0 + 1]![j0]!;
  const v11 = r[i0 + 1]![j0 + 1]!;
  return (v00 * (1 - dj) + v01 * dj) * (1 - di) + (v10 * (1 - dj) + v11 * dj) * di;
}

const ON_GRID = 1e-6;

/**
 * Is (K, C) inside the robust region? Conservative: a point between grid
 * points is inside only if all corners of its grid cell are; a grid point is
 * inside if it is.
 */
export function insideRobust(map: Pick<StabilityMap, 'kad' | 'cad' | 'robust'>, K: number, C: number): boolean {
  const pos = gridPosition(map, K, C);
  if (!pos) return false;
  const s = map.robust.stable;
  const is = Math.abs(pos.i - Math.round(pos.i)) < ON_GRID ? [Math.round(pos.i)] : [Math.floor(pos.i), Math.ceil(pos.i)];
  const js = Math.abs(pos.j - Math.round(pos.j)) < ON_GRID ? [Math.round(pos.j)] : [Math.floor(pos.j), Math.ceil(pos.j)];
  return is.every((i) => js.every((j) => s[i]?.[j] === true));
}

/**
 * Log-scaled distance between two gain settings, the metric of the backend's
 * `nearest_stable`: hypot(ln(1 + K1) - ln(1 + K2), ln(1 + C1) - ln(1 + C2)), K in N/m, C in N s/m.
 */
export function gainDistance(K1: number, C1: number, K2: number, C2: number): number {
  return Math.hypot(Math.log1p(K1) - Math.log1p(K2), Math.log1p(C1) - Math.log1p(C2));
}

/**
 * (K, C) itself when inside the robust region, else the nearest robust grid
 * point (log-scaled distance). `clamped` tells whether it moved; null when the
 * map has no robust point at all.
 */
export function clampToRobust(
  map: Pick<StabilityMap, 'kad' | 'cad' | 'robust'>,
  K: number,
  C: number,
): { K: number; C: number; clamped: boolean } | null {
  if (insideRobust(map, K, C)) return { K, C, clamped: false };
  let best: { K: number; C: number } | null = null;
  let bestD = Infinity;
  // Outside the map's range the distance is still measured to the grid.
  const k = K > 0 ? K : map.kad[0]!;
  const c = Number.isFinite(C) ? C : map.cad[0]!;
  map.robust.stable.forEach((row, i) =>
    row.forEach((ok, j) => {
      if (!ok) return;
      const d = gainDistance(k, c, map.kad[j]!, map.cad[i]!);
      if (d < bestD) {
        bestD = d;
        best = { K: map.kad[j]!, C: map.cad[i]! };
      }
    }),
  );
  if (best === null) return null;
  const b = best as { K: number; C: number };
  return { K: b.K, C: b.C, clamped: true };
}

/** One boundary curve traced across C_ad rows. */
export interface BoundaryCurve {
  pole_kind: Crossing['pole_kind'];
  becomes_stable: boolean;
  /** [K_ad, C_ad] points in increasing C_ad. */
  points: [number, number][];
}

/**
 * Join the per-row K_ad crossings into curves: a crossing continues the curve
 * of the previous row with the same direction and pole kind that ends nearest
 * to it (within a factor of 3 in K_ad); otherwise it starts a new curve.
 */
export function boundaryCurves(rows: StabilityMap['boundaries']): BoundaryCurve[] {
  const curves: BoundaryCurve[] = [];
  let open: BoundaryCurve[] = [];
  for (const row of rows) {
    const next: BoundaryCurve[] = [];
    const taken = new Set<BoundaryCurve>();
    for (const cr of row.crossings) {
      let best: BoundaryCurve | null = null;
      let bestD = Math.log(3);
      for (const curve of open) {
        if (taken.has(curve) || curve.pole_kind !== cr.pole_kind || curve.becomes_stable !== cr.becomes_stable) continue;
        const last = curve.points[curve.points.length - 1]!;
        const d = Math.abs(Math.log(cr.kad / last[0]));
        if (d < bestD) {
          bestD = d;
          best = curve;
        }
      }
      if (best === null) {
        best = { pole_kind: cr.pole_kind, becomes_stable: cr.becomes_stable, points: [] };
        curves.push(best);
      }
      taken.add(best);
      best.points.push([cr.kad, row.cad]);
      next.push(best);
    }
    open = next;
  }
  return curves;
}

/** Piston range of a planned trajectory, as the backend's `planned_stroke_range_m`. */
export function strokeRange(kind: 'hold' | 'step' | 'sine', amplitude_m: number): [number, number] {
  if (!Number.isFinite(amplitude_m) || kind === 'hold') return [0, 0];
  if (kind === 'step') return [Math.min(0, amplitude_m), Math.max(0, amplitude_m)];
  return [-Math.abs(amplitude_m), Math.abs(amplitude_m)];
}

/** Default map axes that contain (K, C): K_ad 100 N/m..1 MN/m (log), C_ad 0..60 N s/m, widened as needed. */
export function mapAxes(K: number, C: number, nK = 160, nC = 90): { kad: Axis; cad: Axis } {
  let lo = 100;
  let hi = 1e6;
  if (K > 0 && Number.isFinite(K)) {
    while (K < lo * 1.5 && lo > 1) lo /= 10;
    while (K > hi / 1.5 && hi < 1e7) hi *= 10;
  }
  let cHi = 60;
  if (Number.isFinite(C) && C > cHi / 1.25) cHi = Math.min(1e6, Math.ceil((C * 1.5) / 10) * 10);
  return { kad: { lo, hi, n: nK }, cad: { lo: 0, hi: cHi, n: nC } };
}

/**
 * Round (K, C) for the form's text fields, as few digits as keep the point
 * inside the robust region (3 significant digits, then more): the typed text
 * must not leave the region the map put the point in.
 */
export function roundInside(
  map: Pick<StabilityMap, 'kad' | 'cad' | 'robust'>,
  K: number,
  C: number,
): { K: number; C: number } {
  for (const digits of [3, 4, 5, 6]) {
    const k = Number(K.toPrecision(digits));
    const c = C === 0 ? 0 : Number(C.toPrecision(digits));
    if (insideRobust(map, k, c)) return { K: k, C: c };
  }
  return { K, C };
}
