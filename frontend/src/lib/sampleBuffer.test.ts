import { describe, expect, it } from 'vitest';
import type { TelemetrySamples } from '../api/types';
import { RollingSampleBuffer } from './sampleBuffer';

/** Batch of samples at the given times, with x = t metres and force = 10·t. */
function batch(times: number[]): TelemetrySamples {
  return { t_s: times, x_d_m: times, x_c_m: times, x_m: times, force_N: times.map((t) => 10 * t) };
}

const range = (from: number, to: number, step: number) => {
  const out: number[] = [];
  for (let i = 0; from + i * step <= to + 1e-9; i++) out.push(Math.round((from + i * step) * 1e6) / 1e6);
  return out;
};

describe('RollingSampleBuffer', () => {
  it('starts empty', () => {
    const b = new RollingSampleBuffer(10);
    expect(b.length).toBe(0);
    expect(b.latestT).toBeNull();
    expect(b.columns()).toEqual([[], [], [], [], []]);
  });

  it('converts positions to mm and keeps force in N', () => {
    const b = new RollingSampleBuffer(10);
    b.push({ t_s: [1], x_d_m: [0.02], x_c_m: [-0.01], x_m: [0.015], force_N: [12.5] });
    const [t, xd, xc, x, f] = b.columns();
    expect(t).toEqual([1]);
    expect(xd[0]).toBeCloseTo(20);
    expect(xc[0]).toBeCloseTo(-10);
    expect(x[0]).toBeCloseTo(15);
    expect(f).toEqual([12.5]);
  });

  it('keeps only the last window of seconds', () => {
    const b = new RollingSampleBuffer(10);
    b.push(batch(range(0, 5, 0.5)));
    b.push(batch(range(5.5, 25, 0.5)));
    const [t] = b.columns();
    expect(t[0]).toBe(15);
    expect(t[t.length - 1]).toBe(25);
    expect(b.total).toBe(51);
  });

  it('stays correct across internal compaction', () => {
    const b = new RollingSampleBuffer(1);
    let t = 0;
    for (let i = 0; i < 500; i++) {
      b.push(batch(range(t, t + 0.009, 0.001)));
      t += 0.01;
    }
    const [times, , , x] = b.columns();
    expect(b.total).toBe(5000);
    expect(times.length).toBe(x.length);
    expect(times[times.length - 1]!).toBeCloseTo(4.999, 6);
    expect(times[0]!).toBeGreaterThanOrEqual(4.999 - 1 - 1e-9);
    expect(times.length).toBeLessThanOrEqual(1001);
  });

  it('caps the number of samples', () => {
    const b = new RollingSampleBuffer(1000, 100);
    b.push(batch(range(0, 499, 1)));
    expect(b.length).toBe(100);
    expect(b.columns()[0][0]).toBe(400);
  });

  it('drops non-finite times and duplicates, maps bad values to gaps', () => {
    const b = new RollingSampleBuffer(10);
    b.push({
      t_s: [0, Number.NaN, 1, 1, 0.5, 2],
      x_d_m: [0, 0, Number.NaN, 9, 9, 0.001],
      x_c_m: [0, 0, 0, 9, 9, 0],
      x_m: [0, 0, Number.POSITIVE_INFINITY, 9, 9, 0],
      force_N: [0, 0, 1, 9, 9, 2],
    });
    const [t, xd, , x, f] = b.columns();
    expect(t).toEqual([0, 1, 2]);
    expect(xd).toEqual([0, null, 1]);
    expect(x).toEqual([0, null, 0]);
    expect(f).toEqual([0, 1, 2]);
    expect(b.total).toBe(6);
  });

  it('starts over when time jumps back by more than the window', () => {
    const b = new RollingSampleBuffer(10);
    b.push(batch([100, 101]));
    b.push(batch([1, 2]));
    expect(b.columns()[0]).toEqual([1, 2]);
  });

  it('bumps version on every change and returns fresh arrays', () => {
    const b = new RollingSampleBuffer(10);
    const v0 = b.version;
    b.push(batch([1]));
    expect(b.version).toBeGreaterThan(v0);
    const a = b.columns();
    b.push(batch([2]));
    expect(a[0]).toEqual([1]);
  });
});
