// Typed calls and wire types of a patient's identifications (leg impedance, seed 003).
import { request } from './client';

const enc = encodeURIComponent;

export type ParameterName = 'K1' | 'K2' | 'K3' | 'C1' | 'C2' | 'C3' | 'J1' | 'J2' | 'J3';

export interface ParameterEstimate {
  value: number;
  /** Standard error (posterior: includes the inertia prior); null when not finite. */
  std: number | null;
  rel_std: number | null;
  /** Relative standard error from the data alone; above the threshold = unidentifiable. */
  data_rel_std: number | null;
  identifiable: boolean;
  unit: string;
}

export interface Traces {
  t_s: number[];
  measured_m: number[];
  predicted_m: number[];
}

export interface RecordFit {
  configuration: { label: string; angles_deg: number[] };
  n_samples: number;
  n_estimation: number;
  rms_residual_m: number;
  simulation_rms_m: number;
  validation_rms_m: number | null;
  noise_std_m: number;
  traces?: Traces;
}

export interface EquivalentStd {
  mass_kg: number | null;
  damping_N_s_per_m: number | null;
  stiffness_N_per_m: number | null;
}

export interface Equivalent {
  configuration: string;
  mass_kg: number;
  damping_N_s_per_m: number;
  stiffness_N_per_m: number;
  std: EquivalentStd;
}

export interface FootModel {
  model: string;
  parameters: Record<'M' | 'C' | 'K', ParameterEstimate>;
  fit: { rms_residual_m: number; validation_rms_m: number | null };
}

export interface RigSuggestion {
  after_record: number;
  configuration: string;
  predicted_worst_rel_std: number | null;
  worst_parameter: string | null;
  fallback?: string;
}

export interface RigProtocol {
  rig: 'simulated';
  configurations: string[];
  designs: { configuration: string; band_hz: [number, number]; peak_force_N: number; predicted_peak_m: number }[];
  suggestions: RigSuggestion[];
  truth: Record<ParameterName, number> | null;
}

export interface IdentificationResult {
  model: string;
  parameters: Record<ParameterName, ParameterEstimate>;
  fit: { rms_residual_m: number; validation_rms_m: number | null; records?: RecordFit[] };
  unidentifiable: string[];
  unidentifiable_threshold_rel_std: number;
  equivalent?: Equivalent;
  equivalent_by_configuration?: Equivalent[];
  foot_model?: Record<string, FootModel>;
  prior?: { inertia_kg_m2: number[]; rel_std: number; source: string } | null;
  rig?: RigProtocol;
  /** Identifications of source `device`: the run on the pneumatic rig. */
  device?: DeviceRunInfo;
  converged?: boolean;
}

export interface LiveSamples {
  record: number;
  configuration: string;
  t_s: number[];
  force_N: number[];
  displacement_m: number[];
}

export interface RunProgress {
  record: number;
  records: number;
  configuration: string | null;
  /** `setting-up`: a device run putting the rig in the configuration and designing the excitation. */
  stage: 'queued' | 'confirm-pose' | 'setting-up' | 'exciting' | 'fitting' | 'done';
  fraction: number;
  overall: number;
  live: LiveSamples | null;
  suggestion?: string;
  /** Device run: the current configuration's angles (θ1, θ2, θ3) [deg]. */
  angles_deg?: number[];
  /** Device run: the current configuration's session (null while setting up). */
  session_id?: string | null;
  session_ids?: string[];
  /** Device run: the pooled fit so far, one entry per finished record, in run order. */
  fits?: DeviceQuality[];
  fitted_records?: number;
  /** Device run: a stop under way, its reason ("stopped by ana"). */
  stopping?: string;
}

/** A device run's fit quality of one record (pooled fit). */
export interface DeviceQuality {
  configuration: string;
  /** Simulated output's NRMSE fit [%]; null when the record has no spread. */
  fit_percent: number | null;
  simulation_rms_m: number;
  rms_residual_m: number;
  validation_rms_m: number | null;
  n_samples: number;
  session_id?: string;
}

export interface DeviceSuggestion {
  configuration: string;
  predicted_worst_rel_std?: number | null;
  worst_parameter?: string | null;
}

/** `result.device` of an identification of source `device`. */
export interface DeviceRunInfo {
  device_id: string;
  configurations: string[];
  session_ids: string[];
  duration_s: number;
  seed: number;
  force_gain: number;
  period_s: number | null;
  quality: DeviceQuality[];
  suggestion: DeviceSuggestion | null;
}

export interface Identification {
  id: number;
  patient_id: number;
  created_by: number;
  created_at: string;
  finished_at: string | null;
  /** `device`: run on a pneumatic rig over Zenoh; `rig`: the simulated rig; `upload`: records sent as CSV. */
  source: 'upload' | 'rig' | 'device' | string;
  status: 'running' | 'done' | 'failed';
  error: string | null;
  configurations: string[];
  result: IdentificationResult | null;
  progress?: RunProgress | null;
  /** Device run: its sessions (mode identification), one per configuration, as they start. */
  session_ids?: string[] | null;
  /** Once done: the result's parameters. */
  parameters?: Record<ParameterName, ParameterEstimate> | null;
}

/** What one session of mode `identification` ran with (`GET /api/sessions/{id}/identification`). */
export interface IdentificationSession {
  session_id: string;
  configuration: { label: string; angles_deg: number[] } | null;
  /** The rig's force-loop gain kp [N/N]: the valves' target is r + kp (r − F). */
  force_gain_kp: number | null;
  duration_s: number | null;
  seed: number | null;
  design: {
    band_hz: [number, number] | null;
    target_peak_m: number | null;
    predicted_peak_m: number | null;
    peak_force_N: number | null;
    n_samples: number | null;
    period_s: number | null;
  } | null;
  force_loop: {
    kp_max: number | null;
    spectral_radius: number | null;
    force_pole_abs: number | null;
    tau_a_s: number | null;
    air_stiffness_N_per_m: number | null;
  } | null;
  limits: { max_force_N: number | null; safe_band_m: number | null; stroke_m: [number, number] | null } | null;
  /** The device run it belongs to, and its place in it. */
  run: { identification_id: number; status: string; record: number | null; records: number; fit_percent: number | null } | null;
  /** `recording`, or `session row` when the recording is gone (then only some of it is known). */
  source: string;
}

export interface RigRunRequest {
  /** Omitted: start in configuration 2 and follow the suggestions (4 records). */
  configurations?: string[];
  duration_s: number;
}

export interface DeviceRunRequest {
  device_id: string;
  /** Table 1 configurations 1-4, in the order run (default 1-4). */
  configurations?: number[];
  /** Excitation per configuration [s], 5-60 (default 20). */
  duration_s?: number;
  /** Force-loop gain kp, 0-50 (default 10). */
  force_gain?: number;
  seed?: number;
}

export interface UploadRequest {
  records: { configuration: string; csv: string }[];
}

export const identifications = {
  list: (patientId: number, signal?: AbortSignal, background = false) =>
    request<Identification[]>(`/api/patients/${enc(patientId)}/identifications`, { signal, background }),
  get: (id: number, signal?: AbortSignal, background = false) =>
    request<Identification>(`/api/identifications/${enc(id)}`, { signal, background }),
  startRigRun: (patientId: number, body: RigRunRequest) =>
    request<Identification>(`/api/patients/${enc(patientId)}/identifications/rig-run`, { method: 'POST', body }),
  /**
   * Start seed 003's protocol on a pneumatic rig. The server checks every
   * configuration's excitation (compute pool) before answering: give it time.
   */
  startDeviceRun: (patientId: number, body: DeviceRunRequest) =>
    request<Identification>(`/api/patients/${enc(patientId)}/identifications/device-run`, {
      method: 'POST',
      body,
      timeoutMs: 60_000,
    }),
  /** The therapist has set the leg to the configuration's angles (a run waiting in stage "confirm-pose"). */
  confirmPose: (identificationId: number) =>
    request<Identification>(`/api/identifications/${enc(identificationId)}/confirm-pose`, { method: 'POST' }),
  /**
   * Stop a device run at whatever step it is (exciting, waiting for a pose, between configurations,
   * fitting). The server answers once the run has ended (up to 10 s): the row then says `failed`.
   */
  stop: (identificationId: number) =>
    request<Identification>(`/api/identifications/${enc(identificationId)}/stop`, { method: 'POST', timeoutMs: 15_000 }),
  /** What a session of mode `identification` ran with: configuration, force gain, excitation design. */
  session: (sessionId: string, signal?: AbortSignal) =>
    request<IdentificationSession>(`/api/sessions/${enc(sessionId)}/identification`, { signal }),
  /** Several MB of CSV: give it longer than the default 8 s. */
  upload: (patientId: number, body: UploadRequest) =>
    request<Identification>(`/api/patients/${enc(patientId)}/identifications`, { method: 'POST', body, timeoutMs: 60_000 }),
};
