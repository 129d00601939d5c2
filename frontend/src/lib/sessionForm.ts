import type { SessionCreate, SessionMode, TrajectoryKind } from '../api/types';

/** Form state keeps numbers as the typed text, so nothing the user typed is lost or rewritten. */
export interface SessionFormValues {
  device_id: string;
  mode: SessionMode;
  K_ad: string;
  C_ad: string;
  M_ad: string;
  trajectory_kind: TrajectoryKind;
  amplitude_m: string;
  frequency_hz: string;
}

export type SessionFormField = keyof SessionFormValues;
export type SessionFormErrors = Partial<Record<SessionFormField, string>>;

export const DEFAULT_SESSION_FORM: SessionFormValues = {
  device_id: '',
  mode: 'active-assisted',
  K_ad: '5000',
  C_ad: '15',
  M_ad: '0',
  trajectory_kind: 'sine',
  amplitude_m: '0.02',
  frequency_hz: '0.2',
};

/** Largest trajectory amplitude accepted, either direction [m]. */
export const MAX_AMPLITUDE_M = 0.1;

/** A bound check of a parsed field: its message, or null when the value is fine. */
export type Check = (n: number) => string | null;

/** Inside [lo, hi] (with the unit in the message). */
export const between = (lo: number, hi: number, unit = ''): Check => (n) =>
  n < lo || n > hi ? `Must be between ${lo} and ${hi}${unit ? ` ${unit}` : ''}` : null;

/**
 * Strict number parse: empty text is an error (Number('') would be 0), and a
 * decimal comma is accepted because many clinic keyboards use one.
 */
export function parseNumber(text: string): { value: number } | { error: string } {
  const trimmed = text.trim();
  if (trimmed === '') return { error: 'Required' };
  const normalised = /^[+-]?\d*,\d+$/.test(trimmed) ? trimmed.replace(',', '.') : trimmed;
  // Only plain decimal / exponent notation: rejects "0x10", "Infinity", "1_000".
  if (!/^[+-]?(\d+\.?\d*|\.\d+)(e[+-]?\d+)?$/i.test(normalised)) return { error: 'Enter a number' };
  const value = Number(normalised);
  if (!Number.isFinite(value)) return { error: 'Enter a finite number' };
  return { value };
}

export function validateSessionForm(v: SessionFormValues): {
  errors: SessionFormErrors;
  request: SessionCreate | null;
} {
  const errors: SessionFormErrors = {};
  const num = (field: SessionFormField, check?: (n: number) => string | null): number => {
    const r = parseNumber(v[field]);
    if ('error' in r) {
      errors[field] = r.error;
      return Number.NaN;
    }
    const problem = check?.(r.value) ?? null;
    if (problem) errors[field] = problem;
    return r.value;
  };
  const nonNegative = (n: number) => (n < 0 ? 'Must be 0 or more' : null);

  if (!v.device_id) errors.device_id = 'Choose a device';
  const K = num('K_ad', nonNegative);
  const C = num('C_ad', nonNegative);
  const M = num('M_ad', nonNegative);
  const amplitude = num('amplitude_m', (n) =>
    Math.abs(n) > MAX_AMPLITUDE_M ? `Must be between −${MAX_AMPLITUDE_M} and ${MAX_AMPLITUDE_M} m` : null,
  );
  const isSine = v.trajectory_kind === 'sine';
  const frequency = isSine ? num('frequency_hz', (n) => (n <= 0 ? 'Must be more than 0' : null)) : null;

  if (Object.keys(errors).length > 0) return { errors, request: null };
  return {
    errors,
    request: {
      device_id: v.device_id,
      mode: v.mode,
      gains: { K_ad_N_per_m: K, C_ad_N_s_per_m: C, M_ad_kg: M },
      trajectory: {
        kind: v.trajectory_kind,
        amplitude_m: amplitude,
        ...(isSine && frequency !== null ? { frequency_hz: frequency } : {}),
      },
    },
  };
}
