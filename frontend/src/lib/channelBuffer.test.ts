import { describe, expect, it } from 'vitest';
import { RollingChannelBuffer, mergeByTime } from './channelBuffer';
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
