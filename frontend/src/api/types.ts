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

/** Settings of a knee-exoskeleton session (seed 000); SI units, angles in rad. */
export interface KneeAssistSettings {
  /** Active-assisted: design range [0, w_f] and comfort bound. */
  w_f_rad_s: number;
  delta: number;
  /** Active-assisted: the designed assistance scaled about the unassisted point (1: as designed). */
  assist_scale?: number;
  /** Active-resistive: fixed gains of x_md = alpha x_h + beta x_h_dot. */
  alpha: number;
  beta_s: number;
  /** Passive: knee = mean + amplitude sin(frequency t). */
  frequency_rad_s: number;
  amplitude_rad: number;
  mean_rad: number;
}

/** Settings of a cable-robot session (seed 001); torques in N·m, forces in N, ranges in degrees. */
export interface CableSettings {
  /** Share of torque versus position opposition, per eq. 41. */
  alpha: number;
  K_tau: number;
  /** Delay of the desired state in samples (active-resistive, eq. 23). */
  N_d: number;
  M_d_Nms2_per_rad: number;
  C_d_Nms_per_rad: number;
  K_d_Nm_per_rad: number;
  f_min_N: number;
  f_max_N: number;
  df_max_N: number;
  /** Narrower than the patient's range, or null for theirs. */
  hip_rom_deg: [number, number] | null;
  knee_rom_deg: [number, number] | null;
}

export interface SessionCreate {
  /** Required by the server; the page adds it to what a form's validator builds. */
  patient_id?: number;
  device_id: string;
  mode: SessionMode;
  /** Pneumatic rig. */
  gains?: Gains;
  trajectory?: Trajectory;
  /** Knee exoskeleton. */
  assist?: Partial<KneeAssistSettings>;
  /** Cable robot. */
  resist?: Partial<CableSettings>;
}

export const REJECT_REASONS = ['nan', 'range', 'stale', 'gap', 'decode'] as const;
export type RejectReason = (typeof REJECT_REASONS)[number];

export interface SessionStats {
  frames: number;
  missed_deadlines: number;
  late_commands?: number;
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
  /** Added with the knee exoskeleton; absent in older payloads (pneumatic). */
  device_kind?: DeviceKind;
  /** Null for devices other than the pneumatic rig. */
  gains: Gains | null;
  trajectory: Trajectory;
  assist?: KneeAssistSettings | null;
  /** Cable robot: its settings and the tau_m calibration in use (null: not calibrated). */
  resist?: CableSettings | null;
  calibration_id?: number | null;
  period_s?: number;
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

/**
 * One telemetry batch: parallel arrays keyed by channel name (the session law's
 * viewer channels; SI units named by suffix), always with `t_s`. The pneumatic
 * rig's are x_d_m, x_c_m, x_m, force_N.
 */
export type TelemetrySamples = { t_s: number[] } & Record<string, number[]>;

/** Live EMG from the server's relay (volts): raw (peak-picked for display) and envelope. */
export interface EmgMessage {
  type: 'emg';
  channels: string[];
  unit: string;
  raw: TelemetrySamples;
  envelope: TelemetrySamples;
  frames: number;
  gaps: number;
  missing_samples: number;
  rejected: number;
}

export type StreamMessage =
  | { type: 'telemetry'; samples: TelemetrySamples }
  | { type: 'session'; session: SessionRead }
  | EmgMessage;

/** A band of the fuzzy OFAC schedule with its rule's gains. */
export interface DesignBand {
  name: string;
  w_lo_rad_s: number;
  w_hi_rad_s: number;
  alpha: number;
  beta: number;
  assistance_ratio: number;
}

/** `GET /api/sessions/{id}/assist`: what a knee session started with. */
export interface SessionAssist {
  mode: SessionMode;
  assist: KneeAssistSettings;
  design: {
    bands?: DesignBand[];
    ofac?: { alpha: number; beta: number };
    assistance_ratio?: Record<string, number>;
    resistive?: { alpha: number; beta: number };
    passive?: { frequency_rad_s: number; amplitude_rad: number; mean_rad: number };
  } | null;
}
