import { describe, expect, it } from 'vitest';
import type { TelemetrySamples } from '../api/types';
import { PNEUMATIC_SERIES, RollingChannelBuffer, mergeByTime } from './channelBuffer';
import { LiveEmg } from './emgLive';

describe('RollingChannelBuffer', () => {
  it('keeps any channels, scales on read and marks non-finite values as gaps', () => {
    const b = new RollingChannelBuffer(10);
    b.push({ t_s: [0, 0.01], knee_angle_rad: [0, Math.PI / 2], alpha: [1, Number.NaN] });
    expect(b.channels).toEqual(['knee_angle_rad', 'alpha']);
    const [t, angle, alpha, missing] = b.columns([
      { channel: 'knee_angle_rad', factor: 180 / Math.PI },
      { channel: 'alpha' },
      { channel: 'nope' },
    ]);
    expect(t).toEqual([0, 0.01]);
    expect(angle![1]).toBeCloseTo(90);
    expect(alpha).toEqual([1, null]);
    expect(missing).toEqual([null, null]);
    expect(b.latest('knee_angle_rad')).toBeCloseTo(Math.PI / 2);
    expect(b.latest('alpha')).toBeNull();
    expect(b.total).toBe(2);
  });

  it('learns a late channel with nulls before it', () => {
    const b = new RollingChannelBuffer(10);
    b.push({ t_s: [0], a: [1] });
    b.push({ t_s: [1], a: [2], b: [5] });
    expect(b.columns([{ channel: 'a' }, { channel: 'b' }])).toEqual([[0, 1], [1, 2], [null, 5]]);
  });

  it('rolls the window, drops repeated times and restarts on a clock jump back', () => {
    const b = new RollingChannelBuffer(1);
    const t = Array.from({ length: 300 }, (_, i) => i * 0.01);
    b.push({ t_s: t, x_m: t });
    expect(b.length).toBeGreaterThanOrEqual(100); // 1.99 .. 2.99 s, give or take rounding
    expect(b.length).toBeLessThanOrEqual(101);
    b.push({ t_s: [2.5], x_m: [0] }); // out of order: ignored
    expect(b.latestT).toBeCloseTo(2.99);
    b.push({ t_s: [0.1], x_m: [7] }); // the clock restarted
    expect(b.columns([{ channel: 'x_m' }])).toEqual([[0.1], [7]]);
    expect(b.total).toBe(302);
  });
});

describe('RollingChannelBuffer read as the pneumatic chart (PNEUMATIC_SERIES)', () => {
  /** Batch of samples at the given times, with x = t metres and force = 10·t. */
  function batch(times: number[]): TelemetrySamples {
    return { t_s: times, x_d_m: times, x_c_m: times, x_m: times, force_N: times.map((t) => 10 * t) };
  }

  const range = (from: number, to: number, step: number) => {
    const out: number[] = [];
    for (let i = 0; from + i * step <= to + 1e-9; i++) out.push(Math.round((from + i * step) * 1e6) / 1e6);
    return out;
  };
  const columns = (b: RollingChannelBuffer) => b.columns(PNEUMATIC_SERIES);

  it('starts empty', () => {
    const b = new RollingChannelBuffer(10);
    expect(b.length).toBe(0);
    expect(b.latestT).toBeNull();
    expect(columns(b)).toEqual([[], [], [], [], []]);
  });

  it('converts positions to mm and keeps force in N', () => {
    const b = new RollingChannelBuffer(10);
    b.push({ t_s: [1], x_d_m: [0.02], x_c_m: [-0.01], x_m: [0.015], force_N: [12.5] });
    const [t, xd, xc, x, f] = columns(b);
    expect(t).toEqual([1]);
    expect(xd![0]).toBeCloseTo(20);
    expect(xc![0]).toBeCloseTo(-10);
    expect(x![0]).toBeCloseTo(15);
    expect(f).toEqual([12.5]);
  });

  it('keeps only the last window of seconds', () => {
    const b = new RollingChannelBuffer(10);
    b.push(batch(range(0, 5, 0.5)));
    b.push(batch(range(5.5, 25, 0.5)));
    const [t] = columns(b);
    expect(t[0]).toBe(15);
    expect(t[t.length - 1]).toBe(25);
    expect(b.total).toBe(51);
  });

  it('stays correct across internal compaction', () => {
    const b = new RollingChannelBuffer(1);
    let t = 0;
    for (let i = 0; i < 500; i++) {
      b.push(batch(range(t, t + 0.009, 0.001)));
      t += 0.01;
    }
    const [times, , , x] = columns(b);
    expect(b.total).toBe(5000);
    expect(times.length).toBe(x!.length);
    expect(times[times.length - 1]!).toBeCloseTo(4.999, 6);
    expect(times[0]!).toBeGreaterThanOrEqual(4.999 - 1 - 1e-9);
    expect(times.length).toBeLessThanOrEqual(1001);
  });

  it('caps the number of samples', () => {
    const b = new RollingChannelBuffer(1000, 100);
    b.push(batch(range(0, 499, 1)));
    expect(b.length).toBe(100);
    expect(columns(b)[0][0]).toBe(400);
  });

  it('drops non-finite times and duplicates, maps bad values to gaps', () => {
    const b = new RollingChannelBuffer(10);
    b.push({
      t_s: [0, Number.NaN, 1, 1, 0.5, 2],
      x_d_m: [0, 0, Number.NaN, 9, 9, 0.001],
      x_c_m: [0, 0, 0, 9, 9, 0],
      x_m: [0, 0, Number.POSITIVE_INFINITY, 9, 9, 0],
      force_N: [0, 0, 1, 9, 9, 2],
    });
    const [t, xd, , x, f] = columns(b);
    expect(t).toEqual([0, 1, 2]);
    expect(xd).toEqual([0, null, 1]);
    expect(x).toEqual([0, null, 0]);
    expect(f).toEqual([0, 1, 2]);
    expect(b.total).toBe(6);
  });

  it('starts over when time jumps back by more than the window', () => {
    const b = new RollingChannelBuffer(10);
    b.push(batch([100, 101]));
    b.push(batch([1, 2]));
    expect(columns(b)[0]).toEqual([1, 2]);
  });

  it('bumps version on every change and returns fresh arrays', () => {
    const b = new RollingChannelBuffer(10);
    const v0 = b.version;
    b.push(batch([1]));
    expect(b.version).toBeGreaterThan(v0);
    const a = columns(b);
    b.push(batch([2]));
    expect(a[0]).toEqual([1]);
  });
});

describe('mergeByTime', () => {
  it('puts two streams on one axis, sharing equal times', () => {
    const out = mergeByTime({ t: [0, 2, 4], cols: [[1, 2, 3]] }, { t: [0, 1, 4, 5], cols: [[10, 11, 12, 13]] });
    expect(out).toEqual([
      [0, 1, 2, 4, 5],
      [1, null, 2, 3, null],
      [10, 11, null, 12, 13],
    ]);
  });
});

describe('LiveEmg', () => {
  it('keeps raw and envelope per channel in mV on one time axis, with the counters', () => {
    const e = new LiveEmg(10);
    e.push({
      type: 'emg',
      channels: ['rectus_femoris'],
      unit: 'V',
      raw: { t_s: [0, 0.004], rectus_femoris: [1e-4, -3e-4] },
      envelope: { t_s: [0, 0.004], rectus_femoris: [5e-5, 6e-5] },
      frames: 2,
      gaps: 1,
      missing_samples: 20,
      rejected: 0,
    });
    const [t, raw, env] = e.columns('rectus_femoris');
    expect(t).toEqual([0, 0.004]);
    expect(raw![1]).toBeCloseTo(-0.3);
    expect(env![0]).toBeCloseTo(0.05);
    expect(e.counters).toEqual({ frames: 2, gaps: 1, missing_samples: 20, rejected: 0 });
    expect(e.total).toBe(2);
  });
});
