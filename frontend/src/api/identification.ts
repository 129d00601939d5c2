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
  stage: 'queued' | 'exciting' | 'fitting' | 'done';
  fraction: number;
  overall: number;
  live: LiveSamples | null;
  suggestion?: string;
}

export interface Identification {
  id: number;
  patient_id: number;
  created_by: number;
  created_at: string;
  finished_at: string | null;
  source: 'upload' | 'rig' | string;
  status: 'running' | 'done' | 'failed';
  error: string | null;
  configurations: string[];
  result: IdentificationResult | null;
  progress?: RunProgress | null;
}

export interface RigRunRequest {
  /** Omitted: start in configuration 2 and follow the suggestions (4 records). */
  configurations?: string[];
  duration_s: number;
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
  /** Several MB of CSV: give it longer than the default 8 s. */
  upload: (patientId: number, body: UploadRequest) =>
    request<Identification>(`/api/patients/${enc(patientId)}/identifications`, { method: 'POST', body, timeoutMs: 60_000 }),
};
