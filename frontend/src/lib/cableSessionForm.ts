// The cable robot's part of the New-session form (seed 001): its settings as typed
// text, checked with the server's bounds (CableSettings) and turned into `resist`. Pure.

import type { CableSettings, SessionCreate, SessionMode } from '../api/types';
import { between, parseNumber, type Check } from './sessionForm';

export interface CableFormValues {
  alpha: string;
  K_tau: string;
  N_d: string;
  M_d: string;
  C_d: string;
  K_d: string;
  f_min_N: string;
  f_max_N: string;
  df_max_N: string;
  /** Blank: the patient's range. */
  hip_lo_deg: string;
  hip_hi_deg: string;
  knee_lo_deg: string;
  knee_hi_deg: string;
}

export type CableFormField = keyof CableFormValues;
export type CableFormErrors = Partial<Record<CableFormField, string>>;

/** The server's defaults (eq. 41 and Table 4); the range of motion is the patient's. */
export const DEFAULT_CABLE_FORM: CableFormValues = {
  alpha: '0.8',
  K_tau: '0.8',
  N_d: '2',
  M_d: '1',
  C_d: '12',
  K_d: '25',
  f_min_N: '0.1',
  f_max_N: '100',
  df_max_N: '2',
  hip_lo_deg: '',
  hip_hi_deg: '',
  knee_lo_deg: '',
  knee_hi_deg: '',
};

const IMPEDANCE: CableFormField[] = ['M_d', 'C_d', 'K_d'];
const FORCES: CableFormField[] = ['f_min_N', 'f_max_N', 'df_max_N'];
export const RANGE_FIELDS: CableFormField[] = ['hip_lo_deg', 'hip_hi_deg', 'knee_lo_deg', 'knee_hi_deg'];

/** The fields each mode uses (passive: alpha = K_tau = 0, no delay; the range always applies). */
export const CABLE_MODE_FIELDS: Record<SessionMode, CableFormField[]> = {
  'active-resistive': ['alpha', 'K_tau', 'N_d', ...IMPEDANCE, ...FORCES, ...RANGE_FIELDS],
  'active-assisted': ['alpha', 'K_tau', ...IMPEDANCE, ...FORCES, ...RANGE_FIELDS],
  passive: [...IMPEDANCE, ...FORCES, ...RANGE_FIELDS],
};

const above = (lo: number, hi: number, unit: string): Check => (n) =>
  n <= lo || n > hi ? `Must be more than ${lo} and at most ${hi} ${unit}` : null;

// The same bounds as the server's schema, so a typo is caught here; whether the limits
// are feasible with the robot's and the patient's is the server's check (its 422 is shown).
const CHECKS: Record<CableFormField, Check> = {
  alpha: between(0, 1),
  K_tau: between(0, 5),
  N_d: (n) => (!Number.isInteger(n) || n < 1 || n > 50 ? 'Must be a whole number of samples from 1 to 50' : null),
  M_d: above(0, 100, 'N·m·s²/rad'),
  C_d: above(0, 1000, 'N·m·s/rad'),
  K_d: between(0, 1000, 'N·m/rad'),
  f_min_N: between(0, 1000, 'N'),
  f_max_N: above(0, 1000, 'N'),
  df_max_N: above(0, 1000, 'N'),
  hip_lo_deg: between(-180, 180, '°'),
  hip_hi_deg: between(-180, 180, '°'),
  knee_lo_deg: between(-180, 180, '°'),
  knee_hi_deg: between(-180, 180, '°'),
};

/** A joint's range from its two fields: both blank (the patient's), or both set and ordered. */
function range(
  v: CableFormValues,
  lo: CableFormField,
  hi: CableFormField,
  values: Partial<Record<CableFormField, number>>,
  errors: CableFormErrors,
): [number, number] | null | undefined {
  const blankLo = v[lo].trim() === '';
  const blankHi = v[hi].trim() === '';
  if (blankLo && blankHi) return null;
  if (blankLo || blankHi) {
    errors[blankLo ? lo : hi] = 'Give both ends of the range, or neither (the patient’s range)';
    return undefined;
  }
  const a = values[lo];
  const b = values[hi];
  if (a === undefined || b === undefined) return undefined;
  if (a >= b) {
    errors[hi] = 'Must be above the low end';
    return undefined;
  }
  return [a, b];
}

/**
 * Check the mode's fields and build the request (`resist` holds what the mode uses;
 * the server fills the rest with its defaults). Angles in degrees, as the patient's limits.
 */
export function validateCableForm(
  deviceId: string,
  mode: SessionMode,
  v: CableFormValues,
): { errors: CableFormErrors & { device_id?: string }; request: SessionCreate | null } {
  const errors: CableFormErrors & { device_id?: string } = {};
  if (!deviceId) errors.device_id = 'Choose a device';
  const values: Partial<Record<CableFormField, number>> = {};
  for (const field of CABLE_MODE_FIELDS[mode]) {
    if (RANGE_FIELDS.includes(field) && v[field].trim() === '') continue; // checked as a pair below
    const r = parseNumber(v[field]);
    if ('error' in r) {
      errors[field] = r.error;
      continue;
    }
    const problem = CHECKS[field](r.value);
    if (problem) errors[field] = problem;
    else values[field] = r.value;
  }
  if (values.f_min_N !== undefined && values.f_max_N !== undefined && values.f_min_N >= values.f_max_N) {
    errors.f_max_N = 'Must be above the minimum tension';
  }
  const hip = range(v, 'hip_lo_deg', 'hip_hi_deg', values, errors);
  const knee = range(v, 'knee_lo_deg', 'knee_hi_deg', values, errors);
  if (Object.keys(errors).length > 0) return { errors, request: null };
  const resist: Partial<CableSettings> = {
    M_d_Nms2_per_rad: values.M_d,
    C_d_Nms_per_rad: values.C_d,
    K_d_Nm_per_rad: values.K_d,
    f_min_N: values.f_min_N,
    f_max_N: values.f_max_N,
    df_max_N: values.df_max_N,
  };
  if (mode !== 'passive') {
    resist.alpha = values.alpha;
    resist.K_tau = values.K_tau;
  }
  if (mode === 'active-resistive') resist.N_d = values.N_d;
  if (hip) resist.hip_rom_deg = hip;
  if (knee) resist.knee_rom_deg = knee;
  return { errors, request: { device_id: deviceId, mode, resist } };
}
