// Client of the stability-region API (`/api/stability/...`, backend/stability/views.py).
// Field names mirror the JSON exactly; values are SI.
import { request } from './client';

/** Parameter overrides by short name (as `rehab stability --set`). */
export interface StabilityOverrides {
  m?: number;
  c?: number;
  k?: number;
  tau?: number;
  Kp?: number;
  Kd?: number;
  mf?: number;
  cf?: number;
  kf?: number;
  T?: number;
  Mad?: number;
}

export interface Axis {
  lo: number;
  hi: number;
  n: number;
}

export interface LegImpedance {
  mass_kg: number;
  damping_N_s_per_m: number;
  stiffness_N_per_m: number;
}

/** What the region must hold for: the planned stroke and the patient's leg (± 2 standard errors). */
export interface RobustSpec {
  leg?: LegImpedance | null;
  leg_std?: LegImpedance | null;
  stroke_range_m?: [number, number] | null;
  max_spectral_radius?: number;
}

export interface MapRequest extends RobustSpec {
  rig: string;
  overrides?: StabilityOverrides;
  /** Log spaced, lo > 0. */
  kad: Axis;
  /** Linear. */
  cad: Axis;
}

export interface Crossing {
  kad: number;
  pole_kind: 'real' | 'complex';
  /** Stable just above this K_ad. */
  becomes_stable: boolean;
}

export interface StabilityMap {
  rig: string;
  params: Record<string, number>;
  kad: number[];
  cad: number[];
  /** `spectral_radius[i][j]` at `cad[i]`, `kad[j]` (nominal parameters). */
  spectral_radius: number[][];
  /** Unit-circle crossings along K_ad, one entry per `cad` row. */
  boundaries: { cad: number; crossings: Crossing[] }[];
  robust: {
    /** `stable[i][j]`: below `max_spectral_radius` for every stroke stiffness and leg case. */
    stable: boolean[][];
    max_spectral_radius: number;
    n_cases: number;
    stiffness_range_N_per_m: [number, number];
  };
}

export interface CheckRequest extends RobustSpec {
  rig: string;
  overrides?: StabilityOverrides;
  K_ad_N_per_m: number;
  C_ad_N_s_per_m: number;
  M_ad_kg?: number;
}

export interface GainCheck {
  ok: boolean;
  spectral_radius: number;
  reason: string;
  nearest_stable: { K_ad_N_per_m: number; C_ad_N_s_per_m: number } | null;
  max_spectral_radius: number;
  margin: number;
  limiting_case: Record<string, number | string>;
  n_cases: number;
}

export interface RootLocusRequest {
  rig: string;
  overrides?: StabilityOverrides;
  cad: number;
  kad: Axis;
}

export interface RootLocus {
  rig: string;
  cad: number;
  kad: number[];
  /** `poles[j]` at `kad[j]`: `[re, im]` pairs, dominant first. */
  poles: [number, number][][];
  spectral_radius: number[];
  crossings: Crossing[];
}

// A map is a few hundred ms of server work on a loaded machine; allow for it.
const SLOW_MS = 20_000;

export const stabilityApi = {
  rigs: (signal?: AbortSignal) => request<{ rigs: string[] }>('/api/stability/rigs', { signal }),
  map: (body: MapRequest, signal?: AbortSignal) =>
    request<StabilityMap>('/api/stability/map', { method: 'POST', body, signal, timeoutMs: SLOW_MS }),
  check: (body: CheckRequest, signal?: AbortSignal) =>
    request<GainCheck>('/api/stability/check', { method: 'POST', body, signal, timeoutMs: SLOW_MS }),
  rootLocus: (body: RootLocusRequest, signal?: AbortSignal) =>
    request<RootLocus>('/api/stability/root-locus', { method: 'POST', body, signal, timeoutMs: SLOW_MS }),
};
