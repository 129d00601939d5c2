// Typed calls and wire types of a patient's cable-robot calibrations (tau_m, seed 001).
import { request } from './client';

const enc = encodeURIComponent;

export interface JointPair {
  hip: number;
  knee: number;
}

/** Measured (eq. 17) and fitted (eq. 19) tau_m every n-th sample, N·m; angles in rad. */
export interface CalibrationSeries {
  t_s: number[];
  tau_m_measured_hip_Nm: number[];
  tau_m_measured_knee_Nm: number[];
  tau_m_fit_hip_Nm: number[];
  tau_m_fit_knee_Nm: number[];
  theta_hip_rad: number[];
  theta_knee_rad: number[];
  stride: number;
}

export interface CalibrationResult {
  held_out_rms_Nm: JointPair;
  held_out_measured_rms_Nm: JointPair;
  training_rms_Nm: JointPair;
  held_out_from_s: number;
  duration_s: number;
  n_training: number;
  n_held_out: number;
  tracking_rms_rad?: JointPair;
  theta_range_deg?: { hip: [number, number]; knee: [number, number] };
  /** One calibration only (GET .../cable-calibrations/{id}). */
  series?: CalibrationSeries;
}

export interface CalibrationProgress {
  stage: 'moving' | 'fitting';
  t_s: number;
  fraction: number;
  duration_s: number;
  session_id: string;
}

export interface CableCalibration {
  id: number;
  patient_id: number;
  created_by: number;
  created_at: string;
  finished_at: string | null;
  device_id: string;
  session_id: string | null;
  status: 'running' | 'done' | 'failed';
  error: string | null;
  held_out_rms_Nm: JointPair | null;
  relax: { asked: boolean; confirmed?: boolean; how?: string } | null;
  result: CalibrationResult | null;
  fit?: Record<string, unknown> | null;
  progress?: CalibrationProgress | null;
}

const base = (patientId: number) => `/api/patients/${enc(patientId)}/cable-calibrations`;

export const calibrations = {
  list: (patientId: number, signal?: AbortSignal, background = false) =>
    request<CableCalibration[]>(base(patientId), { signal, background }),
  get: (patientId: number, id: number, signal?: AbortSignal, background = false) =>
    request<CableCalibration>(`${base(patientId)}/${enc(id)}`, { signal, background }),
  /** Starting asks the device, starts the session's worker and recorder: allow as long as a session start. */
  start: (patientId: number, deviceId: string) =>
    request<CableCalibration>(base(patientId), { method: 'POST', body: { device_id: deviceId }, timeoutMs: 25_000 }),
};
