import { describe, expect, it } from 'vitest';
import { cycleEvery, cycleEveryRadPerS } from './clinicalLabels';

describe('movement speed', () => {
  it('gives a frequency as the time of one cycle', () => {
    expect(cycleEvery(0.2)).toBe('one cycle every 5.0 s');
    expect(cycleEvery(0.05)).toBe('one cycle every 20 s');
    expect(cycleEvery(0)).toBeNull();
    expect(cycleEvery(null)).toBeNull();
    expect(cycleEveryRadPerS(2 * Math.PI)).toBe('one cycle every 1.0 s');
  });
});
