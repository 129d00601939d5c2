import { describe, expect, it } from 'vitest';
import type { StabilityMap } from '../../api/stability';
import {
  boundaryCurves,
  clampToRobust,
  gainDistance,
  gridPosition,
  insideRobust,
  interpolateRadius,
  linScale,
  linTicks,
  logScale,
  logTicks,
  mapAxes,
  radiusColor,
  roundGain,
  shortNumber,
  strokeRange,
} from './stabilityMath';

/** A 3 x 4 map: kad 100, 1000, 10000, 100000 (log), cad 0, 10, 20. */
function smallMap(stable: boolean[][]): StabilityMap {
  return {
    rig: 'seed-002',
    params: {},
    kad: [100, 1000, 10000, 100000],
    cad: [0, 10, 20],
    spectral_radius: [
      [3, 1.5, 0.9, 1.1],
      [2, 0.95, 0.85, 1.05],
      [1.2, 0.9, 0.8, 1.02],
    ],
    boundaries: [],
    robust: { stable, max_spectral_radius: 0.98, n_cases: 1, stiffness_range_N_per_m: [1e4, 1e4] },
  };
}

const ROBUST = [
  [false, false, true, false],
  [false, true, true, false],
  [false, true, true, false],
];

describe('scales and ticks', () => {
  it('maps log and linear values to pixels and back', () => {
    const s = logScale(100, 1e6, 0, 400);
    expect(s.toPx(100)).toBeCloseTo(0);
    expect(s.toPx(1e4)).toBeCloseTo(200);
    expect(s.fromPx(300)).toBeCloseTo(1e5);
    const l = linScale(0, 60, 300, 0); // y axis: up is larger
    expect(l.toPx(15)).toBeCloseTo(225);
    expect(l.fromPx(0)).toBeCloseTo(60);
  });

  it('ticks decades, with 2 and 5 over few decades', () => {
    expect(logTicks(100, 1e6).map((t) => t.value)).toEqual([100, 1000, 1e4, 1e5, 1e6]);
    expect(logTicks(1000, 1e5).map((t) => t.value)).toEqual([1000, 2000, 5000, 1e4, 2e4, 5e4, 1e5]);
    expect(linTicks(0, 60)).toEqual([0, 10, 20, 30, 40, 50, 60]);
  });

  it('labels numbers shortly and rounds gains to three digits', () => {
    expect([950, 1500, 2e5, 1e6].map(shortNumber)).toEqual(['950', '1.5k', '200k', '1M']);
    expect(roundGain(5012.3)).toBe(5010);
    expect(roundGain(14.637)).toBe(14.6);
    expect(roundGain(0)).toBe(0);
  });
});

describe('colours', () => {
  it('tells stable, marginal and unstable apart', () => {
    const stable = radiusColor(0.5);
    const marginal = radiusColor(0.99);
    const unstable = radiusColor(1.5);
    expect(stable[2]).toBeGreaterThan(stable[0]); // blue
    expect(marginal).toEqual([240, 165, 0]);
    expect(unstable[0]).toBeGreaterThan(unstable[2]); // red
    // Darker with more margin, and darker the faster it diverges.
    expect(radiusColor(0.75)[0]).toBeLessThan(radiusColor(0.95)[0]);
    expect(radiusColor(2.5)[0]).toBeLessThan(radiusColor(1.05)[0]);
  });
});

describe('grid lookups', () => {
  const map = smallMap(ROBUST);

  it('finds fractional grid positions, log in K and linear in C', () => {
    const g = gridPosition(map, 1000, 10)!;
    expect(g.i).toBeCloseTo(1, 12);
    expect(g.j).toBeCloseTo(1, 12);
    const p = gridPosition(map, Math.sqrt(1000 * 10000), 15)!;
    expect(p.i).toBeCloseTo(1.5);
    expect(p.j).toBeCloseTo(1.5);
    expect(gridPosition(map, 50, 10)).toBeNull();
    expect(gridPosition(map, 1000, 25)).toBeNull();
    expect(gridPosition(map, 0, 10)).toBeNull();
  });

  it('interpolates the radius bilinearly', () => {
    expect(interpolateRadius(map, 1000, 10)).toBeCloseTo(0.95);
    expect(interpolateRadius(map, Math.sqrt(1000 * 10000), 10)).toBeCloseTo(0.9);
    expect(interpolateRadius(map, 1000, 5)).toBeCloseTo((1.5 + 0.95) / 2);
    expect(interpolateRadius(map, 1e7, 5)).toBeNull();
  });

  it('is conservative about the robust region between grid points', () => {
    expect(insideRobust(map, 1000, 10)).toBe(true); // a robust grid point
    expect(insideRobust(map, 3000, 15)).toBe(true); // cell with four robust corners
    expect(insideRobust(map, 3000, 5)).toBe(false); // one corner (1000, 0) is not robust
    expect(insideRobust(map, 100, 10)).toBe(false);
    expect(insideRobust(map, 1e7, 10)).toBe(false);
  });
});

describe('clamping to the robust region', () => {
  const map = smallMap(ROBUST);

  it('keeps a point inside', () => {
    expect(clampToRobust(map, 3000, 15)).toEqual({ K: 3000, C: 15, clamped: false });
  });

  it('moves a point outside to the nearest robust grid point in the log metric', () => {
    expect(clampToRobust(map, 150, 10)).toEqual({ K: 1000, C: 10, clamped: true });
    expect(clampToRobust(map, 5e5, 20)).toEqual({ K: 10000, C: 20, clamped: true });
    // Off the map too.
    expect(clampToRobust(map, 5e7, 0)).toEqual({ K: 10000, C: 0, clamped: true });
    // K = 0 (no stiffness) has no place on a log axis: measured from the smallest K.
    expect(clampToRobust(map, 0, 10)?.clamped).toBe(true);
  });

  it('says when there is no robust point at all', () => {
    expect(clampToRobust(smallMap(ROBUST.map((r) => r.map(() => false))), 1000, 10)).toBeNull();
  });

  it('uses the backend metric', () => {
    expect(gainDistance(1000, 15, 2000, 15)).toBeCloseTo(Math.log(2001 / 1001));
    expect(gainDistance(0, 0, 0, 0)).toBe(0);
  });
});

describe('boundary curves', () => {
  it('joins crossings of the same kind across rows and keeps the two boundaries apart', () => {
    const b1 = (kad: number) => ({ kad, pole_kind: 'real' as const, becomes_stable: true });
    const b2 = (kad: number) => ({ kad, pole_kind: 'complex' as const, becomes_stable: false });
    const curves = boundaryCurves([
      { cad: 0, crossings: [b1(2800), b2(21300)] },
      { cad: 10, crossings: [b1(1600), b2(21270)] },
      { cad: 20, crossings: [b2(21260)] }, // boundary 1 left the map (below its K range)
      { cad: 30, crossings: [b1(150), b2(21250)] }, // too far from 1600: a new curve
    ]);
    expect(curves).toHaveLength(3);
    expect(curves[0]!.points).toEqual([
      [2800, 0],
      [1600, 10],
    ]);
    expect(curves[1]!.pole_kind).toBe('complex');
    expect(curves[1]!.points.map((p) => p[1])).toEqual([0, 10, 20, 30]);
    expect(curves[2]!.points).toEqual([[150, 30]]);
  });
});

describe('planned stroke and map axes', () => {
  it('mirrors the backend stroke range', () => {
    expect(strokeRange('sine', 0.05)).toEqual([-0.05, 0.05]);
    expect(strokeRange('step', -0.02)).toEqual([-0.02, 0]);
    expect(strokeRange('hold', 0.05)).toEqual([0, 0]);
    expect(strokeRange('sine', Number.NaN)).toEqual([0, 0]);
  });

  it('widens the axes to contain the gains', () => {
    expect(mapAxes(5000, 15)).toEqual({ kad: { lo: 100, hi: 1e6, n: 160 }, cad: { lo: 0, hi: 60, n: 90 } });
    const wide = mapAxes(2e6, 100);
    expect(wide.kad.hi).toBe(1e7);
    expect(wide.cad.hi).toBe(150);
    expect(mapAxes(120, 15).kad.lo).toBe(10);
  });
});

describe('rounding for the form', () => {
  it('keeps three digits when that stays inside, more when it would not', async () => {
    const { roundInside } = await import('./stabilityMath');
    const map = smallMap(ROBUST);
    expect(roundInside(map, 3012.345, 15.4321)).toEqual({ K: 3010, C: 15.4 });
    // A robust grid point at an unround K: 1020 would fall into the cell towards 100 N/m.
    const edge = { ...map, kad: [123.45, 1234.5, 12345, 123450] };
    expect(insideRobust(edge, 1230, 10)).toBe(false);
    expect(roundInside(edge, 1234.5, 10)).toEqual({ K: 1235, C: 10 });
  });
});
