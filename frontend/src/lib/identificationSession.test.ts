import { describe, expect, it } from 'vitest';
import type { IdentificationSession } from '../api/identification';
import { configurationText, excitationRows, excitationSummary, forceGainText, plain, runText } from './identificationSession';

// As GET /api/sessions/{id}/identification answers for configuration 2 of a 4-configuration run.
const session: IdentificationSession = {
  session_id: 's2',
  configuration: { label: '2', angles_deg: [90, 50, -90] },
  force_gain_kp: 10,
  duration_s: 20,
  seed: 3,
  design: { band_hz: [0.05, 4.2711], target_peak_m: 0.01, predicted_peak_m: 0.0098, peak_force_N: 84.62, n_samples: 1250, period_s: 0.016 },
  force_loop: { kp_max: 25.31, spectral_radius: 0.9712, force_pole_abs: 0.153, tau_a_s: 0.2, air_stiffness_N_per_m: 12000 },
  limits: { max_force_N: 300, safe_band_m: 0.02, stroke_m: [-0.125, 0.125] },
  run: { identification_id: 12, status: 'done', record: 2, records: 4, fit_percent: 97.14 },
  source: 'recording',
};

describe('an identification session in its review', () => {
  it('says in one line what the session was, in place of the admittance gains', () => {
    expect(excitationSummary(session)).toBe(
      'configuration 2 (θ1 = 90°, θ2 = 50°, θ3 = −90°) · force gain kp 10 N/N · 20 s random force');
    expect(excitationSummary(null)).toBe('—');
  });
  it('lists the excitation and the force loop with their units', () => {
    const rows = Object.fromEntries(excitationRows(session).map((r) => [r.key, r.value]));
    expect(rows).toEqual({
      configuration: 'configuration 2 (θ1 = 90°, θ2 = 50°, θ3 = −90°)',
      'force-gain': 'kp 10 N/N (stable below 25.3 N/N, force pole |z| 0.15)',
      duration: '20 s random force, seed 3',
      band: '0.05–4.3 Hz',
      'peak-displacement': '10 mm target, 9.8 mm predicted',
      'peak-force': '84.6 N (force limit 300 N)',
      'safe-band': '±20 mm of foot displacement',
      'force-loop': 'valve lag τa 0.2 s · air stiffness 12000 N/m · spectral radius 0.971',
    });
  });
  it('keeps to what a session without its recording still knows (the row and the run)', () => {
    const bare: IdentificationSession = {
      ...session, duration_s: 20, seed: null, design: null, force_loop: null, limits: null, source: 'session row',
    };
    expect(excitationRows(bare).map((r) => r.key)).toEqual(['configuration', 'force-gain', 'duration']);
    expect(excitationRows({ ...bare, configuration: null, force_gain_kp: null, duration_s: null }).map((r) => r.value))
      .toEqual(['—', 'kp —']);
  });
  it('names a custom configuration, the gain, the numbers and the run', () => {
    expect(configurationText({ label: 'custom:95,20,-95', angles_deg: [95, 20, -95] })).toBe(
      'custom configuration (θ1 = 95°, θ2 = 20°, θ3 = −95°)');
    expect(forceGainText(7.5)).toBe('kp 7.5 N/N');
    expect(plain(-0.004321)).toBe('−0.00432');
    expect(runText(session.run)).toBe('record 2 of 4 of identification #12 (done, fit 97.1 %)');
    expect(runText({ ...session.run!, status: 'failed', fit_percent: null })).toBe('record 2 of 4 of identification #12 (failed)');
    expect(runText(null)).toBeNull();
  });
});
