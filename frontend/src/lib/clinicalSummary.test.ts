import { describe, expect, it } from 'vitest';
import {
  emgProgress,
  formatMetric,
  metricFor,
  metricSeries,
  progressByKind,
  romRows,
  summaryRows,
  type ClinicalSummary,
  type ProgressRow,
} from './clinicalSummary';

const knee: ClinicalSummary = {
  version: 2,
  session_id: 's1',
  device_kind: 'knee_exo',
  mode: 'active-assisted',
  duration_s: 3.05,
  range_of_motion: {
    knee: {
      unit: 'deg',
      reached_min_deg: 2.86,
      reached_max_deg: 42.98,
      planned_min_deg: 2.87,
      planned_max_deg: 37.24,
      span_of_planned_pct: 116.7,
    },
  },
  headline: { duration_s: 3.05, knee_span_deg: 40.12, assistance_share_pct: 48.04, knee_tracking_error_rms_deg: null },
  emg: { unit: 'V', channels: { rectus_femoris: { rms_V: 9.3e-5 } } },
  emg_normalisation: 'none',
  events: { start: 1, stop: 1 },
  notes: [],
};

describe('clinical summary rows', () => {
  it('lists the kind headline in order, with units, and EMG in µV', () => {
    const rows = summaryRows(knee);
    expect(rows[0]).toEqual({ key: 'duration_s', label: 'Duration', value: '3.0', unit: 's' });
    const share = rows.find((r) => r.key === 'assistance_share_pct');
    expect(share?.value).toBe('48');
    expect(rows.find((r) => r.key === 'knee_tracking_error_rms_deg')?.value).toBe('—');
    const emg = rows.find((r) => r.key === 'emg_rectus_femoris_rms_V');
    expect(emg).toEqual({ key: 'emg_rectus_femoris_rms_V', label: 'EMG rectus femoris (RMS)', value: '93.0', unit: 'µV' });
  });

  it('shows EMG in %MVC when the summary is normalised by a reference contraction', () => {
    const normalised: ClinicalSummary = {
      ...knee,
      emg: {
        unit: 'V',
        channels: { rectus_femoris: { rms_V: 9.3e-5, rms_pct_mvc: 43.9 }, vastus_lateralis: { rms_V: 1e-4, rms_pct_mvc: null } },
        reference: { id: 3, recorded_at: '2026-12-15T10:00:10Z', session_id: 's0' },
      },
      emg_normalisation: 'mvc',
    };
    const rows = summaryRows(normalised);
    expect(rows.find((r) => r.key === 'emg_rectus_femoris_rms_pct_mvc')).toEqual({
      key: 'emg_rectus_femoris_rms_pct_mvc',
      label: 'EMG rectus femoris (RMS)',
      value: '44',
      unit: '%MVC',
    });
    expect(rows.find((r) => r.key === 'emg_vastus_lateralis_rms_pct_mvc')?.value).toBe('—');
    expect(rows.some((r) => r.key === 'emg_rectus_femoris_rms_V')).toBe(false);
  });

  it('knows no rows for an unknown kind', () => {
    expect(summaryRows({ ...knee, device_kind: 'other' })).toEqual([]);
  });

  it('gives the range of motion reached against planned', () => {
    expect(romRows(knee)).toEqual([{ joint: 'knee', unit: '°', reached: '2.9 to 43.0', planned: '2.9 to 37.2', share: '117' }]);
    const rig = { ...knee, range_of_motion: { stroke: { unit: 'mm', reached_min_mm: -17.66, reached_max_mm: 17.86 } } };
    expect(romRows(rig)[0]).toEqual({ joint: 'stroke', unit: 'mm', reached: '-17.7 to 17.9', planned: '—', share: '—' });
  });

  it('formats a missing or non-finite figure as a dash', () => {
    const metric = metricFor('cable', 'opposition_share_pct');
    expect(metric.unit).toBe('%');
    expect(formatMetric(95.94, metric)).toBe('95.9');
    expect(formatMetric(null, metric)).toBe('—');
    expect(formatMetric(Number.NaN, metric)).toBe('—');
  });
});

describe('progress', () => {
  const row = (kind: string, at: string, span: number | null): ProgressRow => ({
    session_id: at,
    started_at: at,
    stopped_at: null,
    device_kind: kind,
    device_id: 'd',
    mode: 'm',
    state: 'stopped',
    metrics: span === null ? null : { knee_span_deg: span },
    summary_error: span === null ? 'no recording' : null,
  });

  it('groups by kind and makes a time series with gaps for missing figures', () => {
    const rows = [row('knee_exo', '2026-12-01T10:00:00Z', 30), row('cable', '2026-12-02T10:00:00Z', 20), row('knee_exo', '2026-12-03T10:00:00Z', null)];
    const groups = progressByKind(rows);
    expect(Object.keys(groups)).toEqual(['knee_exo', 'cable']);
    const [xs, ys] = metricSeries(groups.knee_exo ?? [], 'knee_span_deg');
    expect(xs).toEqual([Date.parse('2026-12-01T10:00:00Z') / 1000, Date.parse('2026-12-03T10:00:00Z') / 1000]);
    expect(ys).toEqual([30, null]);
  });
});

describe('EMG over the visits', () => {
  const at = (day: number) => `2026-12-0${day}T10:00:00Z`;
  const knee = (day: number, emg: Record<string, number | null> | null): ProgressRow => ({
    session_id: `s${day}`,
    started_at: at(day),
    stopped_at: null,
    device_kind: 'knee_exo',
    device_id: 'exo-1',
    mode: 'active-assisted',
    state: 'stopped',
    metrics: emg === null ? null : { knee_span_deg: 30, ...emg },
    summary_error: emg === null ? 'no recording' : null,
  });
  const volts = (rf: number | null, vl: number | null) => ({
    emg_vastus_lateralis_rms_V: vl,
    emg_rectus_femoris_rms_V: rf,
    emg_rectus_femoris_rms_pct_mvc: null,
    emg_vastus_lateralis_rms_pct_mvc: null,
  });

  it('plots µV when no session has a reference, muscles in the paper order', () => {
    const p = emgProgress([knee(1, volts(9.3e-5, 1e-4)), knee(2, null), knee(3, volts(null, 2e-4))]);
    expect(p?.basis).toBe('volts');
    expect(p?.unit).toBe('µV');
    expect(p?.xs).toEqual([1, 2, 3].map((d) => Date.parse(at(d)) / 1000));
    expect(p?.lines.map((l) => l.label)).toEqual(['rectus femoris', 'vastus lateralis']);
    expect(p?.lines[0]?.values[0]).toBeCloseTo(93, 9);
    expect(p?.lines[0]?.values.slice(1)).toEqual([null, null]);
    expect(p?.lines[1]?.values[2]).toBeCloseTo(200, 9);
    expect(p?.withoutReference).toBe(0);
  });

  it('plots %MVC once a session has a reference; those before it leave gaps and are counted', () => {
    const before = knee(1, volts(9.3e-5, 1e-4));
    const after = knee(2, { ...volts(9e-5, 1e-4), emg_rectus_femoris_rms_pct_mvc: 43.9, emg_vastus_lateralis_rms_pct_mvc: 51 });
    const p = emgProgress([before, after]);
    expect(p?.basis).toBe('mvc');
    expect(p?.unit).toBe('%MVC');
    expect(p?.lines.map((l) => l.values)).toEqual([
      [null, 43.9],
      [null, 51],
    ]);
    expect(p?.withoutReference).toBe(1);
  });

  it('leaves the reference trials themselves out, as gaps on the same dates', () => {
    const trial = { ...knee(1, volts(4e-4, 5e-4)), mode: 'emg-reference' };
    const after = knee(2, { ...volts(9e-5, 1e-4), emg_rectus_femoris_rms_pct_mvc: 22.5, emg_vastus_lateralis_rms_pct_mvc: 20 });
    const p = emgProgress([trial, after]);
    expect(p?.xs).toEqual([1, 2].map((d) => Date.parse(at(d)) / 1000));
    expect(p?.lines[0]?.values).toEqual([null, 22.5]);
    expect(p?.withoutReference).toBe(0);
    expect(p?.trials).toBe(1);
    expect(emgProgress([trial])).toBeNull();
  });

  it('is null without any EMG figure (no summary, or no EMG recorded)', () => {
    expect(emgProgress([])).toBeNull();
    expect(emgProgress([knee(1, null), knee(2, volts(null, null))])).toBeNull();
  });
});
