import { describe, expect, it } from 'vitest';
import { around, channelColumns, clampWindow, fullWindow, MIN_WINDOW_S, pan, sameWindow, zoomOut } from './reviewWindow';
import { displayUnit } from './units';

describe('review window', () => {
  it('clamps into the recording, keeping the width', () => {
    expect(clampWindow({ t0: -2, t1: 3 }, 60)).toEqual({ t0: 0, t1: 5 });
    expect(clampWindow({ t0: 58, t1: 64 }, 60)).toEqual({ t0: 54, t1: 60 });
    expect(clampWindow({ t0: 10, t1: 5 }, 60)).toEqual({ t0: 5, t1: 10 });
    expect(clampWindow({ t0: -10, t1: 100 }, 60)).toEqual({ t0: 0, t1: 60 });
  });
  it('never zooms narrower than the minimum', () => {
    const w = clampWindow({ t0: 5, t1: 5 }, 60);
    expect(w.t1 - w.t0).toBeCloseTo(MIN_WINDOW_S);
  });
  it('zooms out around the centre and pans by a fraction', () => {
    expect(zoomOut({ t0: 20, t1: 30 }, 60)).toEqual({ t0: 15, t1: 35 });
    expect(zoomOut({ t0: 0, t1: 40 }, 60)).toEqual({ t0: 0, t1: 60 });
    expect(pan({ t0: 20, t1: 30 }, 0.5, 60)).toEqual({ t0: 25, t1: 35 });
    expect(pan({ t0: 52, t1: 58 }, 1, 60)).toEqual({ t0: 54, t1: 60 });
  });
  it('centres on an event', () => {
    expect(around(10, 4, 60)).toEqual({ t0: 8, t1: 12 });
    expect(around(0.5, 4, 60)).toEqual({ t0: 0, t1: 4 });
  });
  it('compares windows loosely', () => {
    expect(sameWindow(fullWindow(60), { t0: 0, t1: 60 + 1e-9 })).toBe(true);
    expect(sameWindow(fullWindow(60), { t0: 0, t1: 59 })).toBe(false);
  });
});

describe('channelColumns', () => {
  it('converts to display units and keeps gaps', () => {
    const series = {
      t_s: [0, 0.5, 1],
      channels: { x_m: { min: [0, 0.001, null], max: [0.002, 0.003, null], mean: [0.001, 0.002, null], unit: 'm' } },
    };
    const [t, mean, min, max] = channelColumns(series, 'x_m', displayUnit('m'));
    expect(t).toEqual([0, 0.5, 1]);
    expect(mean).toEqual([1, 2, null]);
    expect(min).toEqual([0, 1, null]);
    expect(max).toEqual([2, 3, null]);
  });
  it('gives gaps for a channel the server did not send', () => {
    const [, mean] = channelColumns({ t_s: [0, 1], channels: {} }, 'p1_Pa', displayUnit('Pa'));
    expect(mean).toEqual([null, null]);
  });
});
