import { describe, expect, it } from 'vitest';
import { ageYears, formatAge, formatIsoDate, localToday, parseIsoDate } from './age';

const day = (s: string) => parseIsoDate(s)!;

describe('parseIsoDate', () => {
  it('reads real calendar days', () => {
    expect(parseIsoDate('1980-05-17')).toEqual({ y: 1980, m: 5, d: 17 });
    expect(parseIsoDate('2024-02-29')).toEqual({ y: 2024, m: 2, d: 29 });
  });
  it.each(['2023-02-29', '2024-13-01', '2024-00-10', '2024-04-31', '24-01-01', '2024-1-1', '', 'x', '2024-01-01T00:00'])(
    'rejects %j',
    (s) => expect(parseIsoDate(s)).toBeNull(),
  );
});

describe('ageYears', () => {
  it('counts whole years, a day before and on the birthday', () => {
    expect(ageYears('1980-05-17', day('2026-05-16'))).toBe(45);
    expect(ageYears('1980-05-17', day('2026-05-17'))).toBe(46);
    expect(ageYears('1980-05-17', day('2026-12-31'))).toBe(46);
  });
  it('is 0 on the day of birth and null in the future', () => {
    expect(ageYears('2026-03-01', day('2026-03-01'))).toBe(0);
    expect(ageYears('2026-03-02', day('2026-03-01'))).toBeNull();
  });
  it('ages someone born on 29 February on 1 March in common years', () => {
    expect(ageYears('2000-02-29', day('2025-02-28'))).toBe(24);
    expect(ageYears('2000-02-29', day('2025-03-01'))).toBe(25);
    expect(ageYears('2000-02-29', day('2028-02-29'))).toBe(28);
  });
  it('is null for an unreadable date', () => {
    expect(ageYears('not a date', day('2026-01-01'))).toBeNull();
    expect(formatAge('nope', day('2026-01-01'))).toBe('—');
    expect(formatAge('1990-01-01', day('2026-01-01'))).toBe('36 y');
  });
});

describe('localToday', () => {
  it('uses the local calendar', () => {
    const now = new Date(2026, 0, 5, 23, 59);
    expect(formatIsoDate(localToday(now))).toBe('2026-01-05');
  });
});
