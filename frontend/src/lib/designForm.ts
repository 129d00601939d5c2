// The design page's inputs: typed text per field, checked and turned into the
// `POST /api/assist/design` body. Pure.

import type { DesignRequest } from '../api/knee';
import { parseNumber } from './sessionForm';

export type DesignField = 'I_h' | 'B_h' | 'K_h' | 'K_s' | 'B_s' | 'w_f' | 'delta';
export type DesignValues = Record<DesignField, string>;

/** Seed 000's Table 2 (human and SEA), the paper's 10 rad/s range; delta is not given in the paper. */
export const DEFAULT_DESIGN_FORM: DesignValues = {
  I_h: '3.38',
  B_h: '3.5',
  K_h: '54.7',
  K_s: '1905',
  B_s: '9.47',
  w_f: '10',
  delta: '0.3',
};

export const DESIGN_FIELDS: { field: DesignField; label: string; unit?: string; key: keyof DesignRequest }[] = [
  { field: 'I_h', label: 'I_h inertia', unit: 'kg·m²', key: 'I_h_kg_m2' },
  { field: 'B_h', label: 'B_h damping', unit: 'N·m·s/rad', key: 'B_h_N_m_s_per_rad' },
  { field: 'K_h', label: 'K_h stiffness', unit: 'N·m/rad', key: 'K_h_N_m_per_rad' },
  { field: 'K_s', label: 'K_s SEA stiffness', unit: 'N·m/rad', key: 'K_s_N_m_per_rad' },
  { field: 'B_s', label: 'B_s SEA damping', unit: 'N·m·s/rad', key: 'B_s_N_m_s_per_rad' },
  { field: 'w_f', label: 'w_f range', unit: 'rad/s', key: 'w_f_rad_s' },
  { field: 'delta', label: 'δ comfort', key: 'delta' },
];

const POSITIVE = new Set<DesignField>(['I_h', 'K_h', 'K_s', 'w_f']);

export function validateDesignForm(v: DesignValues): { errors: Partial<Record<DesignField, string>>; request: DesignRequest | null } {
  const errors: Partial<Record<DesignField, string>> = {};
  const request: DesignRequest = {};
  for (const { field, key } of DESIGN_FIELDS) {
    const r = parseNumber(v[field]);
    if ('error' in r) {
      errors[field] = r.error;
      continue;
    }
    if (POSITIVE.has(field) ? r.value <= 0 : r.value < 0) errors[field] = POSITIVE.has(field) ? 'Must be more than 0' : 'Must be 0 or more';
    else if (field === 'delta' && r.value >= 0.5) errors[field] = 'Must be less than 0.5 (the phase bound stays convex below it)';
    else request[key] = r.value;
  }
  return Object.keys(errors).length ? { errors, request: null } : { errors, request };
}
