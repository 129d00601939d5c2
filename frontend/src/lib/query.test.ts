import { describe, expect, it } from 'vitest';
import {
  auditFilterErrors,
  auditFiltersFromParams,
  auditFiltersToParams,
  auditQuery,
  EMPTY_AUDIT_FILTERS,
  localDateTimeToIso,
  patientsQuery,
  seriesQuery,
} from './query';

describe('patientsQuery', () => {
  it('encodes the trimmed text, or nothing', () => {
    expect(patientsQuery('')).toBe('');
    expect(patientsQuery('   ')).toBe('');
    expect(patientsQuery(' Ann ')).toBe('?q=Ann');
    expect(patientsQuery('O’Brien & co')).toBe('?q=O%E2%80%99Brien+%26+co');
  });
});

describe('seriesQuery', () => {
  it('lists channels with readable commas and rounds times', () => {
    expect(seriesQuery(['x_m', 'x_c_m', 'force_N'], { t0: 0, t1: 30 }, 2000)).toBe(
      '?channels=x_m,x_c_m,force_N&t0=0&t1=30&max_points=2000',
    );
    expect(seriesQuery(['x_m'], { t0: 1.23456, t1: 2.98765 }, 812.4)).toBe('?channels=x_m&t0=1.235&t1=2.988&max_points=812');
  });
  it('clamps to the recording and the point limits, and never sends an empty window', () => {
    expect(seriesQuery(['x_m'], { t0: -3, t1: 99 }, 50000, 42.5)).toBe('?channels=x_m&t0=0&t1=42.5&max_points=2000');
    expect(seriesQuery(['x_m'], { t0: 5, t1: 2 }, 1)).toBe('?channels=x_m&t0=2&t1=5&max_points=10');
    expect(seriesQuery(['x_m'], { t0: 3, t1: 3 }, 100)).toBe('?channels=x_m&t0=3&t1=3.001&max_points=100');
  });
});

describe('auditQuery', () => {
  it('sends limit and offset even with no filter', () => {
    expect(auditQuery(EMPTY_AUDIT_FILTERS, 0)).toBe('?limit=100&offset=0');
  });
  it('sends set filters, trimmed, and converts local times to ISO', () => {
    const q = auditQuery(
      { actor: ' alice ', action: 'patient.read', patient_id: '7', since: '2026-12-01T08:30', until: '' },
      200,
    );
    const p = new URLSearchParams(q.slice(1));
    expect(p.get('actor')).toBe('alice');
    expect(p.get('action')).toBe('patient.read');
    expect(p.get('patient_id')).toBe('7');
    expect(p.get('since')).toBe(new Date(2026, 11, 1, 8, 30).toISOString());
    expect(p.has('until')).toBe(false);
    expect(p.get('offset')).toBe('200');
    expect(p.get('limit')).toBe('100');
  });
  it('leaves out a patient id that is not a number', () => {
    expect(auditQuery({ ...EMPTY_AUDIT_FILTERS, patient_id: 'abc' }, 0)).toBe('?limit=100&offset=0');
  });
});

describe('audit filters', () => {
  it('reads local date-times and rejects junk', () => {
    expect(localDateTimeToIso('2026-01-02T03:04')).toBe(new Date(2026, 0, 2, 3, 4).toISOString());
    expect(localDateTimeToIso('2026-01-02')).toBe(new Date(2026, 0, 2).toISOString());
    expect(localDateTimeToIso('yesterday')).toBeNull();
    expect(localDateTimeToIso('')).toBeNull();
  });
  it('finds problems before asking the server', () => {
    expect(auditFilterErrors(EMPTY_AUDIT_FILTERS)).toEqual({});
    expect(auditFilterErrors({ ...EMPTY_AUDIT_FILTERS, patient_id: '1.5' })).toEqual({
      patient_id: 'A patient id is a whole number',
    });
    expect(
      auditFilterErrors({ ...EMPTY_AUDIT_FILTERS, since: '2026-02-01T00:00', until: '2026-01-01T00:00' }),
    ).toEqual({ until: 'Must be after “since”' });
  });
  it('round-trips through the page URL', () => {
    const f = { ...EMPTY_AUDIT_FILTERS, actor: 'bob', since: '2026-01-01T10:00' };
    const p = auditFiltersToParams(f, 300);
    expect(p.toString()).toBe('actor=bob&since=2026-01-01T10%3A00&offset=300');
    expect(auditFiltersFromParams(p)).toEqual({ filters: f, offset: 300 });
    expect(auditFiltersFromParams(new URLSearchParams('offset=-5')).offset).toBe(0);
    expect(auditFiltersFromParams(new URLSearchParams('offset=abc')).offset).toBe(0);
  });
});
