import { describe, expect, it } from 'vitest';
import {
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
