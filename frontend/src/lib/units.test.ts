import { describe, expect, it } from 'vitest';
import { channelLabel, displayUnit, formatDisplay, sortChannels, toDisplay } from './units';

describe('displayUnit', () => {
  it('shows positions in mm, pressures in bar, forces in N', () => {
    expect(toDisplay(0.0123, displayUnit('m'))).toBeCloseTo(12.3);
    expect(displayUnit('m').unit).toBe('mm');
    expect(toDisplay(600000, displayUnit('Pa'))).toBeCloseTo(6);
    expect(displayUnit('Pa').unit).toBe('bar');
    expect(toDisplay(42, displayUnit('N'))).toBe(42);
    expect(displayUnit('N').unit).toBe('N');
  });
  it('keeps unknown units as they are', () => {
    expect(displayUnit('V')).toMatchObject({ unit: 'V', factor: 1 });
  });
  it('turns missing values into gaps', () => {
    expect(toDisplay(null, displayUnit('m'))).toBeNull();
    expect(toDisplay(Number.NaN, displayUnit('m'))).toBeNull();
    expect(formatDisplay(undefined, displayUnit('m'))).toBe('—');
    expect(formatDisplay(0.001234, displayUnit('m'))).toBe('1.23');
    expect(formatDisplay(-0.00001, displayUnit('N'))).toBe('0.0');
    expect(formatDisplay(-0.5, displayUnit('N'))).toBe('-0.5');
  });
});

describe('channels', () => {
  it('labels known and unknown channels', () => {
    expect(channelLabel('x_c_m')).toBe('x_c commanded position');
    expect(channelLabel('p1_Pa')).toBe('p1 chamber pressure');
    expect(channelLabel('temperature_V')).toBe('temperature');
    expect(channelLabel('gain')).toBe('gain');
  });
  it('orders positions, velocities, forces, pressures, then the rest', () => {
    const units = { force_N: 'N', p1_Pa: 'Pa', x_m: 'm', v_m_per_s: 'm/s', x_c_m: 'm', u_c_N: 'N', z: '' };
    expect(sortChannels(['force_N', 'p1_Pa', 'z', 'x_m', 'v_m_per_s', 'u_c_N', 'x_c_m'], units)).toEqual([
      'x_m',
      'x_c_m',
      'v_m_per_s',
      'force_N',
      'u_c_N',
      'p1_Pa',
      'z',
    ]);
  });
});
