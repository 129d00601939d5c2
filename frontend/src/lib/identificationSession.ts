// What a session of mode `identification` ran with (seed 003 on the pneumatic rig), in words and
// units, for the session's review: its configuration, the force loop's gain kp and the excitation's
// design. Pure.
import type { IdentificationSession } from '../api/identification';
import { anglesText } from './deviceRun';

/** A number to `digits` significant digits, trailing zeros dropped: 10 → "10", 0.04321 → "0.0432"; '—' when missing. */
export function plain(value: number | null | undefined, digits = 3): string {
  if (typeof value !== 'number' || !Number.isFinite(value)) return '—';
  const text = String(Number(value.toPrecision(digits)));
  return text.startsWith('-') ? `\u2212${text.slice(1)}` : text;
}

/** Metres in millimetres: 0.0098 → "9.8 mm". */
function mm(m: number | null | undefined, digits = 2): string {
  return typeof m === 'number' && Number.isFinite(m) ? `${plain(m * 1000, digits)} mm` : '—';
}

/** "configuration 2 (θ1 = 90°, θ2 = 50°, θ3 = −90°)", or the custom angles; '—' when unknown. */
export function configurationText(c: IdentificationSession['configuration'] | undefined): string {
  if (!c) return '—';
  const name = c.label.startsWith('custom:') ? 'custom configuration' : `configuration ${c.label}`;
  return c.angles_deg?.length === 3 ? `${name} (${anglesText(c.angles_deg)})` : name;
}

/** "kp 10 N/N" (the valves' force target is r + kp (r − F): newtons per newton). */
export function forceGainText(kp: number | null | undefined): string {
  return typeof kp === 'number' && Number.isFinite(kp) ? `kp ${plain(kp)} N/N` : 'kp —';
}

/**
 * The review's one line in place of the admittance gains:
 * "configuration 2 (θ1 = 90°, …) · force gain kp 10 N/N · 20 s random force".
 */
export function excitationSummary(x: IdentificationSession | null | undefined): string {
  if (!x) return '—';
  const parts = [configurationText(x.configuration), `force gain ${forceGainText(x.force_gain_kp)}`];
  if (x.duration_s !== null && x.duration_s !== undefined) parts.push(`${plain(x.duration_s)} s random force`);
  return parts.join(' · ');
}

export interface ExcitationRow {
  key: string;
  label: string;
  value: string;
}

/** The settings one by one, each with its unit; rows whose values the session did not keep are left out. */
export function excitationRows(x: IdentificationSession): ExcitationRow[] {
  const rows: ExcitationRow[] = [
    { key: 'configuration', label: 'Configuration (Table 1)', value: configurationText(x.configuration) },
  ];
  const loop = x.force_loop;
  const margin = [
    loop?.kp_max != null ? `stable below ${plain(loop.kp_max)} N/N` : null,
    loop?.force_pole_abs != null ? `force pole |z| ${plain(loop.force_pole_abs, 2)}` : null,
  ].filter(Boolean);
  rows.push({
    key: 'force-gain', label: 'Force-loop gain',
    value: forceGainText(x.force_gain_kp) + (margin.length ? ` (${margin.join(', ')})` : ''),
  });
  if (x.duration_s != null) {
    rows.push({ key: 'duration', label: 'Excitation', value: `${plain(x.duration_s)} s random force${x.seed != null ? `, seed ${x.seed}` : ''}` });
  }
  const d = x.design;
  if (d?.band_hz && d.band_hz.length === 2) {
    rows.push({ key: 'band', label: 'Force band', value: `${plain(d.band_hz[0], 2)}–${plain(d.band_hz[1], 2)} Hz` });
  }
  if (d && (d.target_peak_m != null || d.predicted_peak_m != null)) {
    rows.push({ key: 'peak-displacement', label: 'Foot displacement peak',
      value: `${mm(d.target_peak_m)} target, ${mm(d.predicted_peak_m)} predicted` });
  }
  if (d?.peak_force_N != null) {
    const limit = x.limits?.max_force_N != null ? ` (force limit ${plain(x.limits.max_force_N)} N)` : '';
    rows.push({ key: 'peak-force', label: 'Peak force', value: `${plain(d.peak_force_N)} N${limit}` });
  }
  if (x.limits?.safe_band_m != null) {
    rows.push({ key: 'safe-band', label: 'Safe band', value: `±${mm(x.limits.safe_band_m, 3)} of foot displacement` });
  }
  if (loop && (loop.tau_a_s != null || loop.air_stiffness_N_per_m != null)) {
    const parts = [
      loop.tau_a_s != null ? `valve lag τa ${plain(loop.tau_a_s)} s` : null,
      loop.air_stiffness_N_per_m != null ? `air stiffness ${plain(loop.air_stiffness_N_per_m)} N/m` : null,
      loop.spectral_radius != null ? `spectral radius ${plain(loop.spectral_radius, 3)}` : null,
    ].filter(Boolean);
    rows.push({ key: 'force-loop', label: 'Force loop', value: parts.join(' · ') });
  }
  return rows;
}

/** "record 2 of 4 of identification #12 (done, fit 97.1 %)"; null outside a run. */
export function runText(run: IdentificationSession['run'] | undefined): string | null {
  if (!run) return null;
  const place = run.record != null ? `record ${run.record} of ${run.records} of ` : '';
  const fit = run.fit_percent != null ? `, fit ${run.fit_percent.toFixed(1)} %` : '';
  return `${place}identification #${run.identification_id} (${run.status}${fit})`;
}
