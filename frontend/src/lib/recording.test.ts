import { describe, expect, it } from 'vitest';
import { normalizeEvents, normalizeSummary } from './recording';

describe('normalizeSummary', () => {
  it('takes the contract names', () => {
    const s = normalizeSummary({ duration_s: 30, frames: 10, lost_frames: 1, channels: {}, tracking_error_rms_mm: 0.5, peak_force_N: 12, events: { estop: 1 } });
    expect(s).toMatchObject({ duration_s: 30, tracking_error_rms_mm: 0.5, peak_force_N: 12, events: { estop: 1 }, truncated: false });
  });
  it('falls back to the reader names and flags a truncated file', () => {
    const s = normalizeSummary({ duration_s: 3, tracking_error_rms_m: 0.0012, peak_interaction_force_N: 40, truncated: true, truncation_reason: 'file ends without a footer' });
    expect(s.tracking_error_rms_mm).toBeCloseTo(1.2);
    expect(s.peak_force_N).toBe(40);
    expect(s.truncated).toBe(true);
    expect(s.truncation_reason).toBe('file ends without a footer');
    expect(s.frames).toBe(0);
  });
});

describe('normalizeEvents', () => {
  it('keeps contract events, sorted', () => {
    expect(normalizeEvents([{ t_s: 5, kind: 'stop', detail: 'by user' }, { t_s: 0, kind: 'start', detail: '' }])).toEqual([
      { t_s: 0, kind: 'start', detail: '' },
      { t_s: 5, kind: 'stop', detail: 'by user' },
    ]);
  });
  it('places t_ns events from the first frame and turns fields into detail', () => {
    expect(normalizeEvents([{ kind: 'gain_change', t_ns: 3_500_000_000, K_ad_N_per_m: 8000 }], 1_000_000_000)).toEqual([
      { t_s: 2.5, kind: 'gain_change', detail: 'K_ad_N_per_m: 8000' },
    ]);
  });
  it('formats an object detail, as the server sends it', () => {
    expect(normalizeEvents([{ t_s: 1, kind: 'stop', detail: { reason: 'stopped by user', by: 'theo' } }])).toEqual([
      { t_s: 1, kind: 'stop', detail: 'reason: stopped by user, by: theo' },
    ]);
    expect(normalizeEvents([{ t_s: 1, kind: 'gain_change', detail: { K_ad_N_per_m: 8000 } }])[0]?.detail).toBe('K_ad_N_per_m: 8000');
  });
  it('drops what cannot be placed', () => {
    expect(normalizeEvents([{ kind: 'x', t_ns: 5 }, null, 'junk'])).toEqual([]);
    expect(normalizeEvents({})).toEqual([]);
  });
});
