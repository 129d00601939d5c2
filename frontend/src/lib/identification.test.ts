import { describe, expect, it } from 'vitest';
import type { Identification, ParameterEstimate } from '../api/identification';
import {
  barScale,
  checkRecordCsv,
  historyPoints,
  historyRange,
  interval,
  parseConfigurations,
  parseDuration,
  PARAMETERS,
  percent,
  progressText,
  residual,
  sig,
} from './identification';

const est = (value: number, std: number | null, identifiable = true): ParameterEstimate => ({
  value, std, rel_std: std === null ? null : std / value, data_rel_std: std === null ? null : std / value, identifiable,
  unit: 'N m/rad',
});

function row(id: number, created_at: string, k1: ParameterEstimate | null, status: Identification['status'] = 'done'): Identification {
  return {
    id, patient_id: 1, created_by: 1, created_at, finished_at: null, source: 'rig', status, error: null, configurations: ['2'],
    result: k1 ? ({ parameters: { K1: k1 } } as unknown as Identification['result']) : null,
  };
}

describe('parameters', () => {
  it('lists K, C, J per joint with units', () => {
    expect(PARAMETERS.map((p) => p.name)).toEqual(['K1', 'K2', 'K3', 'C1', 'C2', 'C3', 'J1', 'J2', 'J3']);
    expect(PARAMETERS[0]).toEqual({ name: 'K1', label: 'hip stiffness', unit: 'N·m/rad' });
    expect(PARAMETERS[8]?.unit).toBe('kg·m²');
  });
  it('gives ±2σ intervals, none without a finite std', () => {
    expect(interval(est(200, 5))).toEqual({ lo: 190, hi: 210 });
    expect(interval(est(200, null))).toBeNull();
  });
  it('formats significant digits and percentages', () => {
    expect(sig(199.72)).toBe('200');
    expect(sig(0.0049811)).toBe('0.00498');
    expect(sig(1.5e-5)).toBe('1.50e-5');
    expect(sig(null)).toBe('—');
    expect(percent(0.3577)).toBe('36 %');
    expect(percent(null)).toBe('—');
  });
});

describe('checkRecordCsv', () => {
  const body = Array.from({ length: 200 }, (_, i) => `${i / 1000},1,0`).join('\n');
  it('accepts the three columns in any order with enough rows', () => {
    expect(checkRecordCsv(`displacement_m,t_s,force_N,extra\n${body}\n`)).toEqual({ ok: true, rows: 200 });
  });
  it('names the missing columns', () => {
    expect(checkRecordCsv(`t_s,force_N\n${body}`)).toEqual({
      ok: false, error: 'missing column(s) displacement_m (need t_s,force_N,displacement_m)',
    });
    expect(checkRecordCsv('\n\n')).toMatchObject({ ok: false, error: expect.stringContaining('empty file') });
  });
  it('refuses too short records', () => {
    expect(checkRecordCsv('t_s,force_N,displacement_m\n0,1,0\n')).toEqual({ ok: false, error: '1 data rows; need at least 200' });
  });
});

describe('run settings', () => {
  it('reads configurations, empty = follow the suggestions', () => {
    expect(parseConfigurations('')).toEqual({ ok: true, value: undefined });
    expect(parseConfigurations(' auto ')).toEqual({ ok: true, value: undefined });
    expect(parseConfigurations('1, 2 3,4')).toEqual({ ok: true, value: ['1', '2', '3', '4'] });
    expect(parseConfigurations('1,5')).toEqual({ ok: false, error: '"5" is not a configuration of Table 1 (1–4)' });
    expect(parseConfigurations('1 '.repeat(9)).ok).toBe(false);
  });
  it('bounds the duration', () => {
    expect(parseDuration('20')).toEqual({ ok: true, value: 20 });
    expect(parseDuration('1').ok).toBe(false);
    expect(parseDuration('abc')).toEqual({ ok: false, error: 'enter a number of seconds' });
  });
});

describe('fit and history', () => {
  it('computes the residual', () => {
    expect(residual({ t_s: [0, 1], measured_m: [1, 3], predicted_m: [0.5, 3.5] })).toEqual([0.5, -0.5]);
  });
  it('puts finished identifications oldest first with their bars', () => {
    const rows = [
      row(3, '2026-03-01T10:00:00Z', est(210, 4, false)),
      row(2, '2026-02-01T10:00:00', null, 'failed'),
      row(1, '2026-01-01T10:00:00Z', est(200, 5)),
      row(4, '2026-04-01T10:00:00Z', null, 'running'),
    ];
    const pts = historyPoints(rows, 'K1');
    expect(pts.map((p) => p.id)).toEqual([1, 3]);
    expect(pts[0]).toMatchObject({ value: 200, lo: 190, hi: 210, identifiable: true });
    expect(pts[1]?.identifiable).toBe(false);
    const [lo, hi] = historyRange(pts);
    expect(lo).toBe(0);
    expect(hi).toBeGreaterThan(218);
    expect(historyRange([])).toEqual([0, 1]);
  });
  it('says where a run is', () => {
    const base = { record: 2, records: 4, configuration: '1', fraction: 0.4, overall: 0.3, live: null };
    expect(progressText({ ...base, stage: 'exciting' })).toBe('Record 2 of 4 · configuration 1 · exciting and recording (40 %)');
    expect(progressText({ ...base, stage: 'queued' })).toBe('Queued: waiting for a computation worker');
    expect(progressText({ ...base, stage: 'done' })).toBe('All 4 records fitted');
  });
});

describe('error bar scale', () => {
  it('takes the smallest scale that holds the interval', () => {
    expect(barScale(200, 196, 204)).toBe(0.02);
    expect(barScale(0.133, 0.091, 0.175)).toBe(0.5);
    expect(barScale(1, -2, 4)).toBe(1.0);
    expect(barScale(1, null, null)).toBe(1.0);
  });
});
