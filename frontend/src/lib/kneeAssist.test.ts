import { describe, expect, it } from 'vitest';
import {
  bandTitle,
  movementSpeed,
  nearestFeasible,
  percentOfScale,
  pathMoves,
  plotFrame,
  scaledGains,
  svgPoints,
  validateAssistChange,
} from './kneeAssist';

describe('knee assistance in clinical terms', () => {
  it('gives an angular frequency as movement speed', () => {
    expect(movementSpeed(10)).toBe('1.6 cycles per second (one bend every 0.6 s)');
    expect(movementSpeed(2 * Math.PI * 0.2)).toBe('0.20 cycles per second (one bend every 5.0 s)');
    expect(movementSpeed(0)).toBeNull();
    expect(movementSpeed(Number.NaN)).toBeNull();
  });

  it('names a band by the movements it covers', () => {
    const slow = { name: 'slow', w_lo_rad_s: 0, w_hi_rad_s: 3.73 };
    const normal = { name: 'normal', w_lo_rad_s: 3.73, w_hi_rad_s: 3.99 };
    const fast = { name: 'fast', w_lo_rad_s: 3.99, w_hi_rad_s: 10 };
    expect(bandTitle(slow, true, false)).toBe('Slow movements: one bend every 1.7 s or slower');
    expect(bandTitle(normal, false, false)).toBe('Normal-speed movements: one bend every 1.6–1.7 s');
    expect(bandTitle(fast, false, true)).toBe('Fast movements: one bend every 1.6 s or faster');
    expect(bandTitle({ name: 'all', w_lo_rad_s: 0, w_hi_rad_s: 10 }, true, true)).toBe(
      'All movements: one bend every 0.6 s or slower',
    );
  });

  it('scales gains about the unassisted point', () => {
    expect(scaledGains(1.2, 0.05, 0.5)).toEqual({ alpha: 1.1, beta: 0.025 });
    expect(scaledGains(1.2, 0.05, 0)).toEqual({ alpha: 1, beta: 0 });
    expect(percentOfScale(0.6)).toBe('60 %');
    expect(percentOfScale(null)).toBe('—');
  });
});

describe('the live assistance change', () => {
  const current = { assist_scale: 1, delta: 0.3 };

  it('sends only what changed', () => {
    expect(validateAssistChange('60', '0.3', current)).toEqual({ errors: {}, change: { assist_scale: 0.6 } });
    expect(validateAssistChange('100', '0,25', current)).toEqual({ errors: {}, change: { delta: 0.25 } });
    expect(validateAssistChange('80', '0.4', current).change).toEqual({ assist_scale: 0.8, delta: 0.4 });
    expect(validateAssistChange('100', '0.3', current)).toEqual({
      errors: { form: 'These are the settings in use already' },
      change: null,
    });
  });

  it('catches typos and values outside the schema', () => {
    expect(validateAssistChange('', '0.3', current).errors.level).toBe('Required');
    expect(validateAssistChange('250', '0.3', current).errors.level).toBe('Must be between 0 and 200 %');
    expect(validateAssistChange('-1', '0.3', current).errors.level).toBe('Must be between 0 and 200 %');
    expect(validateAssistChange('90', '0.5', current).errors.delta).toBe('Must be more than 0 and less than 0.5');
    expect(validateAssistChange('90', 'x', current)).toEqual({ errors: { delta: 'Enter a number' }, change: null });
  });

  it('reads the nearest feasible setting of a refusal', () => {
    const body = { detail: [{ loc: [], msg: 'no', type: 'value_error' }], nearest_feasible: { assist_scale: 1, delta: 0.3 } };
    expect(nearestFeasible(body)).toEqual({ assist_scale: 1, delta: 0.3 });
    expect(nearestFeasible({ detail: 'x' })).toBeNull();
    expect(nearestFeasible({ nearest_feasible: { assist_scale: '1' } })).toBeNull();
    expect(nearestFeasible(undefined)).toBeNull();
  });
});

describe('the feasible-set plot', () => {
  it('frames the boundary and the marked points, β upwards', () => {
    const boundary = { alpha: [1, 1.2, 1.2, 1], beta: [0, 0, 0.05, 0.05] };
    const f = plotFrame(boundary, [{ alpha: 1.3, beta: 0 }], 200, 100, 10, 0);
    expect(f.alphaRange).toEqual([1, 1.3]);
    expect(f.x(1)).toBeCloseTo(10);
    expect(f.x(1.3)).toBeCloseTo(190);
    expect(f.y(0)).toBeCloseTo(90);
    expect(f.y(0.05)).toBeCloseTo(10);
    expect(svgPoints(f, [1, Number.NaN, 1.3], [0, 0, 0.05])).toBe('10.0,90.0 190.0,10.0');
  });

  it('tells a schedule path that moves from a single rule', () => {
    expect(pathMoves({ alpha: [1.003, 1.003, 1.0015], beta: [0.0007, 0.0007, 0.0012] })).toBe(true);
    expect(pathMoves({ alpha: [1.2386, 1.2386], beta: [0.0505, 0.0505] })).toBe(false);
    expect(pathMoves({ alpha: [], beta: [] })).toBe(false);
  });

  it('gives a degenerate set a span to draw in', () => {
    const f = plotFrame({ alpha: [1, 1], beta: [0, 0] }, [], 100, 100);
    expect(f.alphaRange[1]).toBeGreaterThan(f.alphaRange[0]);
    expect(f.betaRange[1]).toBeGreaterThan(f.betaRange[0]);
    expect(Number.isFinite(f.y(0))).toBe(true);
  });
});
