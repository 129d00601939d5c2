// Wire types for users, patients, recordings and the audit log. Field names mirror the JSON.

export const ROLES = ['admin', 'therapist', 'viewer'] as const;
export type Role = (typeof ROLES)[number];

export interface User {
  id: number;
  username: string;
  role: Role;
  display_name: string;
  active: boolean;
  created_at: string;
}

export interface UserCreate {
  username: string;
  password: string;
  role: Role;
  display_name: string;
}

export type UserPatch = Partial<Pick<User, 'role' | 'active' | 'display_name'> & { password: string }>;

export const SEXES = ['female', 'male', 'other'] as const;
export type Sex = (typeof SEXES)[number];

export interface PatientSummary {
  id: number;
  name: string;
  /** YYYY-MM-DD */
  birth_date: string;
  sex: Sex;
  therapist_ids: number[];
  updated_at: string;
}

export interface PatientCreate {
  name: string;
  birth_date: string;
  sex: Sex;
  height_m: number;
  mass_kg: number;
  notes?: string;
}

export type PatientPatch = Partial<PatientCreate>;

export const SEGMENTS = ['thigh', 'shank', 'foot'] as const;
export type Segment = (typeof SEGMENTS)[number];

export interface SegmentParams {
  length_m: number;
  mass_kg: number;
  com_ratio: number;
}

export interface Anthropometrics {
  source: string; // "Winter 2009" | "edited"
  segments: Record<Segment, SegmentParams>;
}

export const JOINTS = ['hip', 'knee', 'ankle'] as const;
export type Joint = (typeof JOINTS)[number];

export type Range = [number, number];

export interface Limits {
  rom_deg: Record<Joint, Range>;
  max_interaction_force_N: number;
  max_joint_torque_Nm: number;
  /** 0–10 scale */
  pain_threshold: number;
  /** Allowed piston range of the pneumatic rig; inside the device's ±0.125 m. */
  stroke_m: Range;
}

export interface Patient extends PatientSummary {
  height_m: number;
  mass_kg: number;
  notes: string;
  viewer_ids: number[];
  anthropometrics: Anthropometrics;
  limits: Limits;
}

export interface Assignments {
  therapist_ids: number[];
  viewer_ids: number[];
}

export type TimelineKind = 'session' | 'identification' | 'created' | 'limits_changed';

export interface TimelineEntry {
  kind: TimelineKind | string;
  at: string;
  title: string;
  session_id?: string | null;
}

export interface ChannelSeries {
  min: (number | null)[];
  max: (number | null)[];
  mean: (number | null)[];
  unit: string;
}

export interface RecordingSeries {
  t_s: number[];
  channels: Record<string, ChannelSeries>;
}

export interface RecordingEvent {
  t_s: number;
  kind: string;
  detail: string;
}

export interface ChannelSummary {
  min: number | null;
  max: number | null;
  mean: number | null;
  rms: number | null;
  unit: string;
}

export interface RecordingSummary {
  duration_s: number;
  frames: number;
  lost_frames: number;
  channels: Record<string, ChannelSummary>;
  tracking_error_rms_mm: number | null;
  peak_force_N: number | null;
  events: Record<string, number>;
}

export interface AuditEntry {
  id: number;
  at: string;
  actor_username: string | null;
  actor_role: string | null;
  action: string;
  target_type: string | null;
  target_id: string | number | null;
  patient_id: number | null;
  ip: string | null;
  outcome: string;
}

export interface AuditPage {
  total: number;
  entries: AuditEntry[];
}
