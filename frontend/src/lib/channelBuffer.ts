// A rolling window of named channels for live charts (any device kind), and the
// time-merge that puts two sample streams on one x axis. Pure: no DOM.

import type { TelemetrySamples } from '../api/types';

/** uPlot's columns: time first, then one array per series (null = gap). */
export type Columns = [number[], ...(number | null)[][]];

/** The pneumatic rig's live chart: x_d desired, x_c commanded, x measured [mm], force [N]. */
export const PNEUMATIC_SERIES: readonly { channel: string; factor?: number }[] = [
  { channel: 'x_d_m', factor: 1000 },
  { channel: 'x_c_m', factor: 1000 },
  { channel: 'x_m', factor: 1000 },
  { channel: 'force_N' },
];

/**
 * Rolling window of telemetry keyed by channel name. Channels are learnt from
 * the batches (a channel first seen late gets nulls before it). Pushing is
 * cheap and never touches the DOM; a chart reads {@link columns} at its own
 * redraw rate, skipping redraws while {@link version} is unchanged.
 */
export class RollingChannelBuffer {
  readonly windowS: number;
  readonly maxSamples: number;
  /** Every sample ever offered, including ones dropped as invalid (what `data-samples` shows). */
  total = 0;
  /** Bumped on every change. */
  version = 0;

  private t: number[] = [];
  private cols = new Map<string, (number | null)[]>();
  private start = 0;

  constructor(windowS = 10, maxSamples = 20_000) {
    this.windowS = windowS;
    this.maxSamples = maxSamples;
  }

  get length(): number {
    return this.t.length - this.start;
  }

  /** Channel names seen so far (without `t_s`), in order of appearance. */
  get channels(): string[] {
    return [...this.cols.keys()];
  }

  get latestT(): number | null {
    return this.length > 0 ? (this.t[this.t.length - 1] as number) : null;
  }

  /** The newest kept value of a channel (null if none or a gap). */
  latest(channel: string): number | null {
    const c = this.cols.get(channel);
    return c && c.length > this.start ? (c[c.length - 1] ?? null) : null;
  }

  push(batch: TelemetrySamples): void {
    const n = batch.t_s.length;
    this.total += n;
    const names = Object.keys(batch).filter((k) => k !== 't_s');
    for (const name of names) {
      if (!this.cols.has(name)) this.cols.set(name, new Array<number | null>(this.t.length).fill(null));
    }
    for (let i = 0; i < n; i++) {
      const t = batch.t_s[i];
      if (t === undefined || !Number.isFinite(t)) continue;
      const last = this.latestT;
      if (last !== null && t <= last) {
        // uPlot needs ascending time. A big jump back means the clock restarted: start over.
        if (t < last - this.windowS) this.clear(true);
        else continue;
      }
      this.t.push(t);
      for (const [name, col] of this.cols) {
        const v = batch[name]?.[i];
        col.push(v !== undefined && Number.isFinite(v) ? v : null);
      }
    }
    this.trim();
    this.version++;
  }

  /**
   * Snapshot of the window: time, then each asked channel scaled by its factor
   * (fresh arrays, safe to hand to uPlot). Unknown channels are all null.
   */
  columns(series: readonly { channel: string; factor?: number }[]): Columns {
    const s = this.start;
    const t = this.t.slice(s);
    const out: (number | null)[][] = series.map(({ channel, factor = 1 }) => {
      const col = this.cols.get(channel);
      if (!col) return new Array<number | null>(t.length).fill(null);
      const part = col.slice(s);
      return factor === 1 ? part : part.map((v) => (v === null ? null : v * factor));
    });
    return [t, ...out];
  }

  /** Forget the samples; `keepChannels` keeps the known channel names. */
  clear(keepChannels = false): void {
    this.t = [];
    if (keepChannels) for (const k of this.cols.keys()) this.cols.set(k, []);
    else this.cols.clear();
    this.start = 0;
    this.version++;
  }

  private trim(): void {
    const last = this.latestT;
    if (last === null) return;
    const cutoff = last - this.windowS;
    while (this.start < this.t.length && (this.t[this.start] as number) < cutoff) this.start++;
    if (this.length > this.maxSamples) this.start = this.t.length - this.maxSamples;
    // Compact now and then instead of shifting on every sample.
    if (this.start > 1024 && this.start * 2 > this.t.length) {
      const s = this.start;
      this.t = this.t.slice(s);
      for (const [k, col] of this.cols) this.cols.set(k, col.slice(s));
      this.start = 0;
    }
  }
}

/**
 * Merge two sample streams onto one ascending time axis (uPlot's aligned
 * data): each keeps its values at its own times and is null at the other's.
 * Equal times share a row. Inputs must be ascending.
 */
export function mergeByTime(
  a: { t: readonly number[]; cols: readonly (readonly (number | null)[])[] },
  b: { t: readonly number[]; cols: readonly (readonly (number | null)[])[] },
): Columns {
  const t: number[] = [];
  const ca = a.cols.map(() => [] as (number | null)[]);
  const cb = b.cols.map(() => [] as (number | null)[]);
  let i = 0;
  let j = 0;
  while (i < a.t.length || j < b.t.length) {
    const ta = i < a.t.length ? (a.t[i] as number) : Infinity;
    const tb = j < b.t.length ? (b.t[j] as number) : Infinity;
    const now = Math.min(ta, tb);
    t.push(now);
    a.cols.forEach((c, k) => ca[k]!.push(ta === now ? (c[i] ?? null) : null));
    b.cols.forEach((c, k) => cb[k]!.push(tb === now ? (c[j] ?? null) : null));
    if (ta === now) i++;
    if (tb === now) j++;
  }
  return [t, ...ca, ...cb];
}
