import type { TelemetrySamples } from '../api/types';

/** Chart-ready columns: time [s], x_d, x_c, x [mm], force [N]. `null` marks a gap. */
export type ChartColumns = [number[], (number | null)[], (number | null)[], (number | null)[], (number | null)[]];

const M_TO_MM = 1000;

function finiteOrNull(v: number | undefined, scale = 1): number | null {
  return v !== undefined && Number.isFinite(v) ? v * scale : null;
}

/**
 * Rolling window of telemetry samples for the live chart.
 * Samples arrive in batches (one per websocket message); the chart reads a snapshot
 * at its own redraw rate, so pushing is cheap and never touches the DOM.
 */
export class RollingSampleBuffer {
  readonly windowS: number;
  readonly maxSamples: number;
  /** Every sample ever offered, including ones dropped as invalid (what `data-samples` shows). */
  total = 0;
  /** Bumped on every change so a reader can skip redraws when nothing is new. */
  version = 0;

  private t: number[] = [];
  private xd: (number | null)[] = [];
  private xc: (number | null)[] = [];
  private x: (number | null)[] = [];
  private f: (number | null)[] = [];
  private start = 0;

  constructor(windowS = 10, maxSamples = 20_000) {
    this.windowS = windowS;
    this.maxSamples = maxSamples;
  }

  get length(): number {
    return this.t.length - this.start;
  }

  /** Time of the newest kept sample, or null when empty. */
  get latestT(): number | null {
    return this.length > 0 ? (this.t[this.t.length - 1] as number) : null;
  }

  push(batch: TelemetrySamples): void {
    const n = batch.t_s.length;
    this.total += n;
    for (let i = 0; i < n; i++) {
      const t = batch.t_s[i];
      if (t === undefined || !Number.isFinite(t)) continue;
      const last = this.latestT;
      if (last !== null && t <= last) {
        // uPlot needs ascending time. A big jump back means the clock restarted: start over.
        if (t < last - this.windowS) this.clear();
        else continue;
      }
      this.t.push(t);
      this.xd.push(finiteOrNull(batch.x_d_m?.[i], M_TO_MM));
      this.xc.push(finiteOrNull(batch.x_c_m?.[i], M_TO_MM));
      this.x.push(finiteOrNull(batch.x_m?.[i], M_TO_MM));
      this.f.push(finiteOrNull(batch.force_N?.[i]));
    }
    this.trim();
    this.version++;
  }

  /** Snapshot of the samples inside the window (fresh arrays, safe to hand to uPlot). */
  columns(): ChartColumns {
    const s = this.start;
    return [this.t.slice(s), this.xd.slice(s), this.xc.slice(s), this.x.slice(s), this.f.slice(s)];
  }

  clear(): void {
    this.t = [];
    this.xd = [];
    this.xc = [];
    this.x = [];
    this.f = [];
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
      this.xd = this.xd.slice(s);
      this.xc = this.xc.slice(s);
      this.x = this.x.slice(s);
      this.f = this.f.slice(s);
      this.start = 0;
    }
  }
}
