// The knee exoskeleton's part of the New-session form: per mode, its settings as
// typed text, checked and turned into `assist` (SI, radians). Pure.

import type { SessionCreate, SessionMode } from '../api/types';
import { between, parseNumber, type Check } from './sessionForm';

export interface KneeFormValues {
  w_f_rad_s: string;
  delta: string;
  alpha: string;
  beta_s: string;
  frequency_rad_s: string;
  amplitude_deg: string;
  mean_deg: string;
}

export type KneeFormField = keyof KneeFormValues;
export type KneeFormErrors = Partial<Record<KneeFormField, string>>;

/** The server's defaults (KneeAssistSettings), angles in whole degrees. */
export const DEFAULT_KNEE_FORM: KneeFormValues = {
  w_f_rad_s: '10',
  delta: '0.3',
  alpha: '0.9',
  beta_s: '-0.01',
  frequency_rad_s: '1',
  amplitude_deg: '17',
  mean_deg: '20',
};

/** The fields each mode uses. */
export const KNEE_MODE_FIELDS: Record<SessionMode, KneeFormField[]> = {
  'active-assisted': ['w_f_rad_s', 'delta'],
  'active-resistive': ['alpha', 'beta_s'],
  passive: ['frequency_rad_s', 'amplitude_deg', 'mean_deg'],
};

const DEG = Math.PI / 180;

// The same bounds as the server's schema (KneeAssistSettings), so a typo is caught here;
// the stability and range checks are the server's (its 422 is shown as is).
const CHECKS: Record<KneeFormField, Check> = {
  w_f_rad_s: (n) => (n <= 0 || n > 40 ? 'Must be more than 0 and at most 40 rad/s' : null),
  delta: (n) => (n <= 0 || n >= 1 ? 'Must be more than 0 and less than 1' : null),
  alpha: between(-5, 5),
  beta_s: between(-1, 1, 's'),
  frequency_rad_s: between(0, 10, 'rad/s'),
  amplitude_deg: (n) => (n < 0 || n > 1.2 / DEG ? `Must be between 0 and ${(1.2 / DEG).toFixed(0)}°` : null),
  mean_deg: (n) => (n < 0 || n > 1.5 / DEG ? `Must be between 0 and ${(1.5 / DEG).toFixed(0)}°` : null),
};

/**
 * Check the mode's fields and build the request (`assist` holds only what the mode uses;
 * the server fills the rest with its defaults).
 */
export function validateKneeForm(
  deviceId: string,
  mode: SessionMode,
  v: KneeFormValues,
): { errors: KneeFormErrors & { device_id?: string }; request: SessionCreate | null } {
  const errors: KneeFormErrors & { device_id?: string } = {};
  if (!deviceId) errors.device_id = 'Choose a device';
  const values: Partial<Record<KneeFormField, number>> = {};
  for (const field of KNEE_MODE_FIELDS[mode]) {
    const r = parseNumber(v[field]);
    if ('error' in r) {
      errors[field] = r.error;
      continue;
    }
    const problem = CHECKS[field](r.value);
    if (problem) errors[field] = problem;
    else values[field] = r.value;
  }
  if (Object.keys(errors).length > 0) return { errors, request: null };
  const assist: NonNullable<SessionCreate['assist']> = {};
  if (mode === 'active-assisted') {
    assist.w_f_rad_s = values.w_f_rad_s;
    assist.delta = values.delta;
  } else if (mode === 'active-resistive') {
    assist.alpha = values.alpha;
    assist.beta_s = values.beta_s;
  } else {
    assist.frequency_rad_s = values.frequency_rad_s;
    assist.amplitude_rad = (values.amplitude_deg ?? 0) * DEG;
    assist.mean_rad = (values.mean_deg ?? 0) * DEG;
  }
  return { errors, request: { device_id: deviceId, mode, assist } };
}
