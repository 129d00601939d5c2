import { describe, expect, it } from 'vitest';
import { fixed, formatDateTime, parseInstant } from './format';

describe('parseInstant', () => {
  it('reads a zone-less timestamp as UTC', () => {
    expect(parseInstant('2026-12-13T06:32:54.968467').toISOString()).toBe('2026-12-13T06:32:54.968Z');
    expect(parseInstant('2026-12-13T06:32:54Z').toISOString()).toBe('2026-12-13T06:32:54.000Z');
    expect(parseInstant('2026-12-13T07:32:54+01:00').toISOString()).toBe('2026-12-13T06:32:54.000Z');
  });
  it('leaves bad text visible', () => {
    expect(formatDateTime('garbage')).toBe('garbage');
    expect(formatDateTime(null)).toBe('—');
  });
});

describe('fixed', () => {
  it('formats numbers and dashes the rest', () => {
    expect(fixed(1.23456, 2)).toBe('1.23');
    expect(fixed(null, 2)).toBe('—');
    expect(fixed(Number.NaN, 1)).toBe('—');
  });
});
