import { describe, expect, it } from 'vitest';
import { compareRows, degreesOf, gain, millivolts, percentOfRatio, reductionPct, settingsSummary, toDb } from './kneeFormat';

describe('knee number formatting', () => {
  it('shows volts as millivolts, ratios as percent, gains to 5 decimals', () => {
    expect(millivolts(0.000312)).toBe('0.312');
    expect(millivolts(null)).toBe('—');
    expect(percentOfRatio(0.25023)).toBe('25.0 %');
    expect(percentOfRatio(-0.00001, 2)).toBe('0.00 %');
    expect(reductionPct(-12.34)).toBe('−12.3 %');
    expect(gain(1.00300333)).toBe('1.00300');
    expect(toDb(1 / 54.7)).toBeCloseTo(-34.76, 2);
    expect(toDb(0)).toBeNull();
    expect(degreesOf(Math.PI / 4)).toBe('45.0');
  });

  it('lays the comparison out as Table 3: per channel, quantity, unassisted, assisted, reduction', () => {
    const rows = compareRows(
      [
        {
          channel: 'vastus_medialis',
          unassisted_max: 0.9717e-3,
          assisted_max: 0.5469e-3,
          unassisted_min: -0.8399e-3,
          assisted_min: -0.6641e-3,
          unassisted_rms: 0.3e-3,
          assisted_rms: 0.18e-3,
          rms_reduction_pct: 40,
          unassisted_peak_envelope: 0.5e-3,
          assisted_peak_envelope: 0.4e-3,
          peak_envelope_reduction_pct: 20,
          unassisted_mean_envelope: 0.2e-3,
          assisted_mean_envelope: 0.1e-3,
          mean_envelope_reduction_pct: 50,
        },
      ],
      (c) => c.replace('_', ' '),
    );
    expect(rows.map((r) => r.metric)).toEqual(['max amplitude', 'min amplitude', 'RMS', 'peak envelope', 'mean envelope']);
    // the paper's Table 3 channel 2 reductions (digest 000.4): 43.7 % and 20.9 %
    expect(rows[0]).toEqual({ channel: 'vastus medialis', metric: 'max amplitude', unit: 'mV', unassisted: '0.972', assisted: '0.547', reduction: '43.7 %' });
    expect(rows[1]!.reduction).toBe('20.9 %');
    expect(rows[2]!.reduction).toBe('40.0 %');
  });

  it('summarises a session’s settings by device kind and mode', () => {
    const assist = { w_f_rad_s: 10, delta: 0.3, alpha: 0.9, beta_s: -0.01, frequency_rad_s: 1, amplitude_rad: 0.3, mean_rad: 0.35 };
    expect(settingsSummary({ mode: 'active-assisted', gains: { K_ad_N_per_m: 5000, C_ad_N_s_per_m: 15, M_ad_kg: 0 } })).toBe(
      'K 5000 N/m · C 15 N·s/m · M 0 kg',
    );
    expect(settingsSummary({ mode: 'active-assisted', device_kind: 'knee_exo', gains: null, assist })).toBe(
      'fuzzy OFAC over 0–10.0 rad/s · δ 0.30',
    );
    expect(settingsSummary({ mode: 'active-assisted', device_kind: 'knee_exo', gains: null, assist: { ...assist, assist_scale: 0.6 } })).toBe(
      'fuzzy OFAC over 0–10.0 rad/s · δ 0.30 · assistance 60 %',
    );
    expect(settingsSummary({ mode: 'active-resistive', device_kind: 'knee_exo', gains: null, assist })).toBe('α 0.9000 · β -0.0100 s');
    expect(settingsSummary({ mode: 'passive', device_kind: 'knee_exo', gains: null, assist })).toBe('1.00 rad/s · ±17.2° about 20.1°');
  });
});
