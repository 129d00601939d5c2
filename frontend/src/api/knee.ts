// Typed calls of the knee exoskeleton's API: the design, a session's stored design, EMG review.
import { request } from './client';
import type { DesignBand, SessionAssist } from './types';

const enc = encodeURIComponent;

/** `POST /api/assist/design` body; every field optional (the server's defaults are seed 000's Table 2). */
export interface DesignRequest {
  I_h_kg_m2?: number;
  B_h_N_m_s_per_rad?: number;
  K_h_N_m_per_rad?: number;
  K_s_N_m_per_rad?: number;
  B_s_N_m_s_per_rad?: number;
  w_f_rad_s?: number;
  delta?: number;
  n_points?: number;
}

export interface DesignCurves {
  unassisted: number[];
  ofac: number[];
  fuzzy_ofac: number[];
}

export interface DesignResponse {
  bands: DesignBand[];
  ofac: { alpha: number; beta: number };
  schedule: { w_rad_s: number[]; alpha: number[]; beta: number[] };
  assistance_ratio: { ofac: number; fuzzy_ofac: number; ias?: number };
  worst_pointwise_assistance: number;
  worst_phase_ratio: number;
  delta: number;
  w_f_rad_s: number;
  stability_bounds: { alpha_max: number };
  natural_frequency_rad_s: number;
  design_time_s: number;
  ias: { inertia_comp_kg_m2: number; damping_comp_N_m_s_per_rad: number; stiffness_comp_N_m_per_rad: number } | null;
  bode: {
    w_rad_s: number[];
    magnitude_rad_per_N_m: DesignCurves;
    phase_rad: DesignCurves;
    pointwise_assistance: { ofac: number[]; fuzzy_ofac: number[] };
    alpha: number[];
    beta_s: number[];
  };
}

export interface EmgChannelSummary {
  name: string;
  peak_envelope: number;
  mean_envelope: number;
  rms: number;
  max_amplitude: number;
  min_amplitude: number;
}

export interface EmgSummary {
  channels: EmgChannelSummary[];
  duration_s: number;
  normalised: boolean;
  unit: string;
  fs_hz: number;
  gaps: number;
  settle_s: number;
}

export interface EmgSeries {
  t_s: (number | null)[];
  n_samples: number;
  decimated: boolean;
  unit: string;
  gaps: number;
  channels: Record<string, { raw_min: (number | null)[]; raw_max: (number | null)[]; envelope: (number | null)[] }>;
}

export interface EmgCompare {
  unit: string;
  channels: import('../lib/kneeFormat').CompareRow[];
  duration_s: { assisted: number; unassisted: number };
  assisted: { id: string; mode: string; started_at: string };
  unassisted: { id: string; mode: string; started_at: string };
}

export const knee = {
  design: (body: DesignRequest, signal?: AbortSignal) =>
    request<DesignResponse>('/api/assist/design', { method: 'POST', body, signal, timeoutMs: 20000 }),
  sessionAssist: (sessionId: string, signal?: AbortSignal) =>
    request<SessionAssist>(`/api/sessions/${enc(sessionId)}/assist`, { signal }),
  emgSummary: (sessionId: string, signal?: AbortSignal) =>
    request<EmgSummary>(`/api/sessions/${enc(sessionId)}/emg/summary`, { signal, timeoutMs: 30000 }),
  emgSeries: (sessionId: string, maxPoints: number, signal?: AbortSignal) =>
    request<EmgSeries>(`/api/sessions/${enc(sessionId)}/emg/series?max_points=${Math.round(maxPoints)}`, {
      signal,
      timeoutMs: 30000,
    }),
  emgCompare: (assisted: string, unassisted: string, signal?: AbortSignal) =>
    request<EmgCompare>(`/api/emg/compare?assisted=${enc(assisted)}&unassisted=${enc(unassisted)}`, {
      signal,
      timeoutMs: 30000,
    }),
};
