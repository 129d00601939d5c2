import { describe, expect, it } from 'vitest';
import { DEFAULT_SESSION_FORM, parseNumber, validateSessionForm, type SessionFormValues } from './sessionForm';

const form = (over: Partial<SessionFormValues> = {}): SessionFormValues => ({
  ...DEFAULT_SESSION_FORM,
  device_id: 'rig-1',
  ...over,
});

describe('parseNumber', () => {
  it.each([
    ['5000', 5000],
    [' 15 ', 15],
    ['-0.02', -0.02],
    ['.5', 0.5],
    ['5.', 5],
    ['1e3', 1000],
    ['0,02', 0.02],
  ])('accepts %j', (text, value) => {
    expect(parseNumber(text)).toEqual({ value });
  });

  it.each([
    ['', 'Required'],
    ['   ', 'Required'],
    ['abc', 'Enter a number'],
    ['0x10', 'Enter a number'],
    ['Infinity', 'Enter a number'],
    ['NaN', 'Enter a number'],
    ['1,000.5', 'Enter a number'],
    ['1e999', 'Enter a finite number'],
  ])('rejects %j', (text, error) => {
    expect(parseNumber(text)).toEqual({ error });
  });
});

describe('validateSessionForm', () => {
  it('builds the request from the defaults, with frequency for sine', () => {
    const { errors, request } = validateSessionForm(form());
    expect(errors).toEqual({});
    expect(request).toEqual({
      device_id: 'rig-1',
      mode: 'active-assisted',
      gains: { K_ad_N_per_m: 5000, C_ad_N_s_per_m: 15, M_ad_kg: 0 },
      trajectory: { kind: 'sine', amplitude_m: 0.02, frequency_hz: 0.2 },
    });
  });

  it('leaves frequency out (and unchecked) for hold and step', () => {
    for (const kind of ['hold', 'step'] as const) {
      const { errors, request } = validateSessionForm(form({ trajectory_kind: kind, frequency_hz: 'junk' }));
      expect(errors).toEqual({});
      expect(request?.trajectory).toEqual({ kind, amplitude_m: 0.02 });
    }
  });

  it('requires a device', () => {
    const { errors, request } = validateSessionForm(form({ device_id: '' }));
    expect(request).toBeNull();
    expect(errors.device_id).toBe('Choose a device');
  });

  it('rejects negative gains, each with its own message', () => {
    const { errors, request } = validateSessionForm(form({ K_ad: '-1', C_ad: '-0.5', M_ad: '-2' }));
    expect(request).toBeNull();
    expect(errors).toEqual({ K_ad: 'Must be 0 or more', C_ad: 'Must be 0 or more', M_ad: 'Must be 0 or more' });
  });

  it('accepts zero gains', () => {
    expect(validateSessionForm(form({ K_ad: '0', C_ad: '0', M_ad: '0' })).errors).toEqual({});
  });

  it('limits amplitude to ±0.1 m inclusive', () => {
    expect(validateSessionForm(form({ amplitude_m: '0.1' })).errors).toEqual({});
    expect(validateSessionForm(form({ amplitude_m: '-0.1' })).errors).toEqual({});
    expect(validateSessionForm(form({ amplitude_m: '0.1001' })).errors.amplitude_m).toMatch(/between/);
    expect(validateSessionForm(form({ amplitude_m: '-0.2' })).errors.amplitude_m).toMatch(/between/);
  });

  it('requires a positive frequency for sine', () => {
    expect(validateSessionForm(form({ frequency_hz: '0' })).errors.frequency_hz).toBe('Must be more than 0');
    expect(validateSessionForm(form({ frequency_hz: '' })).errors.frequency_hz).toBe('Required');
  });

  it('reports non-numbers without touching other fields', () => {
    const { errors } = validateSessionForm(form({ K_ad: 'lots', amplitude_m: '2cm' }));
    expect(errors).toEqual({ K_ad: 'Enter a number', amplitude_m: 'Enter a number' });
  });
});
