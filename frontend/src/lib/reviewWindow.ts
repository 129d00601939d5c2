// Time window of the review charts. Pure, so the zoom logic is unit-tested.
import type { RecordingSeries } from '../api/recordTypes';
import { toDisplay, type DisplayUnit } from './units';

export interface TimeWindow {
  t0: number;
  t1: number;
}

/** Narrowest window the charts zoom to [s]; about ten 1 kHz samples. */
export const MIN_WINDOW_S = 0.01;

/** Keep a window inside [0, duration], at least MIN_WINDOW_S wide, preserving its width where possible. */
export function clampWindow(w: TimeWindow, durationS: number): TimeWindow {
  const total = Math.max(durationS, MIN_WINDOW_S);
  let t0 = Math.min(w.t0, w.t1);
  let t1 = Math.max(w.t0, w.t1);
  let width = Math.min(Math.max(t1 - t0, MIN_WINDOW_S), total);
  if (!Number.isFinite(width)) width = total;
  if (!Number.isFinite(t0)) t0 = 0;
  t0 = Math.min(Math.max(0, t0), total - width);
  t1 = t0 + width;
  return { t0, t1 };
}

export function fullWindow(durationS: number): TimeWindow {
  return { t0: 0, t1: Math.max(durationS, MIN_WINDOW_S) };
}

/** Twice as wide around the same centre. */
export function zoomOut(w: TimeWindow, durationS: number, factor = 2): TimeWindow {
  const c = (w.t0 + w.t1) / 2;
  const half = ((w.t1 - w.t0) * factor) / 2;
  return clampWindow({ t0: c - half, t1: c + half }, durationS);
}

/** Shift by `fraction` of the window's width (negative: earlier). */
export function pan(w: TimeWindow, fraction: number, durationS: number): TimeWindow {
  const d = (w.t1 - w.t0) * fraction;
  return clampWindow({ t0: w.t0 + d, t1: w.t1 + d }, durationS);
}

/** A window of `widthS` centred on `t` (e.g. around an event). */
export function around(t: number, widthS: number, durationS: number): TimeWindow {
  return clampWindow({ t0: t - widthS / 2, t1: t + widthS / 2 }, durationS);
}

export function sameWindow(a: TimeWindow, b: TimeWindow, epsS = 1e-6): boolean {
  return Math.abs(a.t0 - b.t0) < epsS && Math.abs(a.t1 - b.t1) < epsS;
}

/** uPlot columns for one channel, in display units: [t, mean, min, max]; missing values become gaps. */
export function channelColumns(
  series: RecordingSeries,
  channel: string,
  du: DisplayUnit,
): [number[], (number | null)[], (number | null)[], (number | null)[]] {
  const ch = series.channels[channel];
  const t = series.t_s;
  const conv = (arr: (number | null)[] | undefined) => t.map((_, i) => toDisplay(arr?.[i], du));
  return [t, conv(ch?.mean), conv(ch?.min), conv(ch?.max)];
}
