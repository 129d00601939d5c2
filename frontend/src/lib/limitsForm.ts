import { JOINTS, SEGMENTS, type Anthropometrics, type Joint, type Limits, type Segment } from '../api/recordTypes';
import { parseNumber } from './sessionForm';

// ---------- Clinical limits ----------

/** Travel of the pneumatic rig's piston, either way from centre [m]. */
export const DEVICE_STROKE_M = 0.125;
/** Plausible joint angles; the server checks each device's own limits. */
export const ROM_BOUND_DEG = 180;
export const PAIN_SCALE = [0, 10] as const;
/** The devices' own caps; a patient's limits may only narrow them. */
export const DEVICE_MAX_FORCE_N = 1100;
export const DEVICE_MAX_TORQUE_NM = 150;

export type LimitsFormField =
  | `${Joint}_min`
  | `${Joint}_max`
  | 'max_force'
  | 'max_torque'
  | 'pain_threshold'
  | 'stroke_min'
  | 'stroke_max';

export type LimitsFormValues = Record<LimitsFormField, string>;
export type LimitsFormErrors = Partial<Record<LimitsFormField, string>>;

export function limitsToForm(l: Limits): LimitsFormValues {
  const v = {} as LimitsFormValues;
  for (const j of JOINTS) {
    v[`${j}_min`] = String(l.rom_deg[j][0]);
    v[`${j}_max`] = String(l.rom_deg[j][1]);
  }
  v.max_force = String(l.max_interaction_force_N);
  v.max_torque = String(l.max_joint_torque_Nm);
  v.pain_threshold = String(l.pain_threshold);
  v.stroke_min = String(l.stroke_m[0]);
  v.stroke_max = String(l.stroke_m[1]);
  return v;
}

export function validateLimitsForm(v: LimitsFormValues): { errors: LimitsFormErrors; limits: Limits | null } {
  const errors: LimitsFormErrors = {};
  const num = (field: LimitsFormField, check?: (n: number) => string | null): number => {
    const r = parseNumber(v[field]);
    if ('error' in r) {
      errors[field] = r.error;
      return Number.NaN;
    }
    const problem = check?.(r.value) ?? null;
    if (problem) errors[field] = problem;
    return r.value;
  };
  const within = (lo: number, hi: number, unit: string) => (n: number) =>
    n < lo || n > hi ? `Must be between ${lo} and ${hi} ${unit}` : null;
  const upTo = (cap: number, unit: string) => (n: number) =>
    n <= 0 ? 'Must be more than 0' : n > cap ? `At most ${cap} ${unit} (device limit)` : null;
  /** min ≤ max, reported on the max field (both parsed fine). */
  const ordered = (minField: LimitsFormField, maxField: LimitsFormField, lo: number, hi: number) => {
    if (!errors[minField] && !errors[maxField] && lo > hi) errors[maxField] = 'Must not be below the minimum';
  };

  const rom = {} as Record<Joint, [number, number]>;
  for (const j of JOINTS) {
    const lo = num(`${j}_min`, within(-ROM_BOUND_DEG, ROM_BOUND_DEG, '°'));
    const hi = num(`${j}_max`, within(-ROM_BOUND_DEG, ROM_BOUND_DEG, '°'));
    ordered(`${j}_min`, `${j}_max`, lo, hi);
    rom[j] = [lo, hi];
  }
  const force = num('max_force', upTo(DEVICE_MAX_FORCE_N, 'N'));
  const torque = num('max_torque', upTo(DEVICE_MAX_TORQUE_NM, 'N·m'));
  const pain = num('pain_threshold', within(PAIN_SCALE[0], PAIN_SCALE[1], ''));
  const sMin = num('stroke_min', within(-DEVICE_STROKE_M, DEVICE_STROKE_M, 'm'));
  const sMax = num('stroke_max', within(-DEVICE_STROKE_M, DEVICE_STROKE_M, 'm'));
  ordered('stroke_min', 'stroke_max', sMin, sMax);

  if (Object.keys(errors).length > 0) return { errors, limits: null };
  return {
    errors,
    limits: {
      rom_deg: rom,
      max_interaction_force_N: force,
      max_joint_torque_Nm: torque,
      pain_threshold: pain,
      stroke_m: [sMin, sMax],
    },
  };
}

// ---------- Segment anthropometrics ----------

export const SEGMENT_FIELDS = ['length_m', 'mass_kg', 'com_ratio'] as const;
export type SegmentField = (typeof SEGMENT_FIELDS)[number];
export type AnthroFormField = `${Segment}.${SegmentField}`;
export type AnthroFormValues = Record<AnthroFormField, string>;
export type AnthroFormErrors = Partial<Record<AnthroFormField, string>>;

export function anthroToForm(a: Anthropometrics): AnthroFormValues {
  const v = {} as AnthroFormValues;
  for (const s of SEGMENTS) for (const f of SEGMENT_FIELDS) v[`${s}.${f}`] = String(a.segments[s]?.[f] ?? '');
  return v;
}

const SEGMENT_CHECKS: Record<SegmentField, (n: number) => string | null> = {
  length_m: (n) => (n <= 0 || n > 1.5 ? 'Must be more than 0 and at most 1.5 m' : null),
  mass_kg: (n) => (n <= 0 || n > 60 ? 'Must be more than 0 and at most 60 kg' : null),
  com_ratio: (n) => (n <= 0 || n >= 1 ? 'Must be between 0 and 1 (exclusive)' : null),
};

export function validateAnthroForm(v: AnthroFormValues): {
  errors: AnthroFormErrors;
  segments: Anthropometrics['segments'] | null;
} {
  const errors: AnthroFormErrors = {};
  const segments = {} as Anthropometrics['segments'];
  for (const s of SEGMENTS) {
    const seg = { length_m: Number.NaN, mass_kg: Number.NaN, com_ratio: Number.NaN };
    for (const f of SEGMENT_FIELDS) {
      const key: AnthroFormField = `${s}.${f}`;
      const r = parseNumber(v[key]);
      if ('error' in r) {
        errors[key] = r.error;
        continue;
      }
      const problem = SEGMENT_CHECKS[f](r.value);
      if (problem) errors[key] = problem;
      seg[f] = r.value;
    }
    segments[s] = seg;
  }
  return Object.keys(errors).length > 0 ? { errors, segments: null } : { errors, segments };
}
