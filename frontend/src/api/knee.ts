// Typed calls of the knee exoskeleton's API: the design, a session's stored design, EMG review.
import { request } from './client';
import type { AssistChange } from '../lib/kneeAssist';
import type { DesignBand, SessionAssist, SessionRead } from './types';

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

/** The body with `device_id`: design for that knee exoskeleton's own knee model (instead of I_h … B_s). */
export type DeviceDesignRequest = Omit<DesignRequest, 'I_h_kg_m2' | 'B_h_N_m_s_per_rad' | 'K_h_N_m_per_rad' | 'K_s_N_m_per_rad' | 'B_s_N_m_s_per_rad'> & {
  device_id: string;
};

/** One band's feasible (α, β) set of eq. 36 with the designed rule and the fuzzy schedule's path. */
export interface FeasibleSetBand {
  name: string;
  w_lo_rad_s: number;
  w_hi_rad_s: number;
  constraint_range_rad_s: [number, number];
  boundary: { alpha: number[]; beta: number[] };
  designed: { alpha: number; beta: number };
  unassisted: { alpha: number; beta: number };
  schedule_path: { w_rad_s: number[]; alpha: number[]; beta: number[] };
  alpha_max: number;
  /** A live session's: the rule's gains at the current assistance scale. */
  current?: { alpha: number; beta: number };
}

/** `GET /api/sessions/{id}/assist?feasible_set=true`'s `feasible_set`: the design at the current settings. */
export interface LiveFeasibleSet {
  delta: number;
  assist_scale: number;
  /** The most assistance that stays inside eq. 36 at this δ. */
  max_assist_scale: number;
  w_f_rad_s: number;
  bands: DesignBand[];
  ofac: { alpha: number; beta: number };
  assistance_ratio: Record<string, number>;
  feasible_sets: FeasibleSetBand[];
  natural_frequency_rad_s: number;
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
  /** Null when a band's set has no interior to draw (δ → 0). */
  feasible_sets?: FeasibleSetBand[] | null;
  /** Why there are no feasible sets, when there are none. */
  notes?: string[];
  params?: Record<string, number>;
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
  design: (body: DesignRequest | DeviceDesignRequest, signal?: AbortSignal, timeoutMs = 20000) =>
    request<DesignResponse>('/api/assist/design', { method: 'POST', body, signal, timeoutMs }),
  sessionAssist: (sessionId: string, signal?: AbortSignal) =>
    request<SessionAssist>(`/api/sessions/${enc(sessionId)}/assist`, { signal }),
  /** The session's settings with its feasible sets at the current δ and assistance level (a design: ~0.2 s). */
  sessionFeasibleSet: (sessionId: string, signal?: AbortSignal) =>
    request<SessionAssist & { feasible_set: LiveFeasibleSet | null }>(
      `/api/sessions/${enc(sessionId)}/assist?feasible_set=true`,
      // A design in the compute pool: seconds on a machine busy with other work.
      { signal, timeoutMs: 60000 },
    ),
  /**
   * Raise or lower a running knee session's assistance (`PATCH /api/sessions/{id}/gains`):
   * 422 outside eq. 36, its body's `nearest_feasible` the nearest setting inside.
   */
  changeAssist: (sessionId: string, change: AssistChange) =>
    // The server waits up to 30 s for the compute pool's check, then answers 503.
    request<SessionRead>(`/api/sessions/${enc(sessionId)}/gains`, { method: 'PATCH', body: change, timeoutMs: 45000 }),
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
