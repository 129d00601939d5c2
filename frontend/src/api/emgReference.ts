// Typed calls and wire types of a patient's EMG reference contractions (MVC) on the knee exoskeleton.
import { request } from './client';

const enc = encodeURIComponent;

/** The trial's cue while it runs: rest, push as hard as possible, rest; then the MVC is computed. */
export type ReferenceStage = 'rest' | 'contract' | 'relax' | 'computing';

export interface ReferenceProgress {
  stage: ReferenceStage;
  t_s: number;
  fraction: number;
  duration_s: number;
  session_id: string;
  onset_s: number;
  hold_s: number;
  ramp_s: number;
}

export interface ReferenceResult {
  protocol?: { onset_s: number; hold_s: number; ramp_s: number };
  hold_deg?: number;
  contraction?: { asked: boolean; confirmed?: boolean; how?: string } | null;
  /** Done only: the MVC window and per-muscle details. */
  window_s?: number;
  peak_t_s?: Record<string, number>;
  rest_V?: Record<string, number>;
  contrast?: Record<string, number | null>;
  fs_hz?: number;
  gaps?: number;
}

export interface EmgReference {
  id: number;
  patient_id: number;
  created_by: number;
  created_at: string;
  finished_at: string | null;
  device_id: string;
  session_id: string | null;
  status: 'running' | 'done' | 'failed';
  error: string | null;
  /** Per muscle: the best 500 ms window's mean envelope [V] (what envelope figures are divided by). */
  mvc_V: Record<string, number> | null;
  /** Per muscle: the RMS over that window [V] (what RMS figures are divided by). */
  mvc_rms_V: Record<string, number> | null;
  result: ReferenceResult | null;
  progress?: ReferenceProgress | null;
}

const base = (patientId: number) => `/api/patients/${enc(patientId)}/emg-references`;

export const emgReferences = {
  list: (patientId: number, signal?: AbortSignal, background = false) =>
    request<EmgReference[]>(base(patientId), { signal, background }),
  get: (patientId: number, id: number, signal?: AbortSignal, background = false) =>
    request<EmgReference>(`${base(patientId)}/${enc(id)}`, { signal, background }),
  /** Starting asks the device, starts the session's worker and recorder: allow as long as a session start. */
  start: (patientId: number, deviceId?: string) =>
    request<EmgReference>(base(patientId), {
      method: 'POST',
      body: deviceId ? { device_id: deviceId } : {},
      timeoutMs: 25_000,
    }),
};
