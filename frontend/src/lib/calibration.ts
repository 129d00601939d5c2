// Pure helpers of the cable-robot calibration card.
import type { CableCalibration, CalibrationProgress, CalibrationSeries } from '../api/calibration';

/** The calibration active cable sessions use: the newest done one (the list is newest first). */
export function currentCalibration(rows: readonly CableCalibration[]): CableCalibration | null {
  return rows.find((r) => r.status === 'done') ?? null;
}

/** N·m to the milli-newton-metre below 1 N·m (a rounding-level error shows as 0.000), else 2 decimals. */
export function formatTorqueNm(value: number | null | undefined): string {
  if (value === null || value === undefined || !Number.isFinite(value)) return '—';
  const text = value.toFixed(Math.abs(value) < 1 ? 3 : 2);
  return `${text === '-0.000' ? '0.000' : text} N·m`;
}

/** What the progress bar says. */
export function progressText(p: CalibrationProgress | null | undefined): string {
  if (!p) return 'Starting';
  if (p.stage === 'fitting') return 'Fitting τm to the recorded manoeuvre';
  return `Moving the leg: ${p.t_s.toFixed(1)} s of ${p.duration_s.toFixed(0)} s`;
}

/** Measured vs fitted tau_m of one joint, for the chart (time axis and two series). */
export function jointSeries(series: CalibrationSeries, joint: 'hip' | 'knee'): { x: number[]; measured: number[]; fitted: number[] } {
  return joint === 'hip'
    ? { x: series.t_s, measured: series.tau_m_measured_hip_Nm, fitted: series.tau_m_fit_hip_Nm }
    : { x: series.t_s, measured: series.tau_m_measured_knee_Nm, fitted: series.tau_m_fit_knee_Nm };
}

/** Online cable robots, by id. */
export function cableDevices<D extends { id: string; kind: string; online: boolean }>(devices: readonly D[]): D[] {
  return devices.filter((d) => d.kind === 'cable' && d.online).sort((a, b) => a.id.localeCompare(b.id));
}
