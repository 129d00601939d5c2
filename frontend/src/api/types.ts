// Wire types for the backend API. Field names mirror the JSON exactly.

export type DeviceKind = 'pneumatic' | 'knee_exo' | 'cable';

export interface Device {
  id: string;
  kind: DeviceKind;
  online: boolean;
  site: string;
  period_s: number;
  busy_session_id: string | null;
  info: Record<string, unknown>;
}

export const SESSION_MODES = ['passive', 'active-assisted', 'active-resistive'] as const;
export type SessionMode = (typeof SESSION_MODES)[number];

export const TRAJECTORY_KINDS = ['hold', 'step', 'sine'] as const;
export type TrajectoryKind = (typeof TRAJECTORY_KINDS)[number];

export const SESSION_STATES = ['running', 'stopped', 'estopped', 'faulted'] as const;
export type SessionState = (typeof SESSION_STATES)[number];

export interface Gains {
  K_ad_N_per_m: number;
  C_ad_N_s_per_m: number;
  M_ad_kg: number;
}

export interface Trajectory {
  kind: TrajectoryKind;
  amplitude_m: number;
  /** Only meaningful (and only sent) for `sine`. */
  frequency_hz?: number | null;
}

export interface SessionCreate {
  /** Required by the server; filled from `?patient=` by the client when absent. */
  patient_id?: number;
  device_id: string;
  mode: SessionMode;
  gains: Gains;
  trajectory: Trajectory;
}

export const REJECT_REASONS = ['nan', 'range', 'stale', 'gap', 'decode'] as const;
export type RejectReason = (typeof REJECT_REASONS)[number];

export interface SessionStats {
  frames: number;
  missed_deadlines: number;
  period_error_p99_s: number | null;
  rejected: Record<RejectReason, number>;
}

export interface DeviceFlags {
  safe_state: boolean;
  estop_latched: boolean;
  watchdog_tripped: boolean;
}

export interface SessionRead {
  id: string;
  device_id: string;
  mode: SessionMode;
  state: SessionState;
  gains: Gains;
  trajectory: Trajectory;
  started_at: string;
  stopped_at: string | null;
  stop_reason: string | null;
  stats: SessionStats;
  device_flags: DeviceFlags;
  /** Added with clinical records; optional so older payloads still parse. */
  patient_id?: number;
  therapist_id?: number | null;
  recording?: { available: boolean; duration_s: number | null };
}

/** One telemetry batch: parallel arrays, metres / newtons / seconds. */
export interface TelemetrySamples {
  t_s: number[];
  x_d_m: number[];
  x_c_m: number[];
  x_m: number[];
  force_N: number[];
}

export type StreamMessage =
  | { type: 'telemetry'; samples: TelemetrySamples }
  | { type: 'session'; session: SessionRead };
