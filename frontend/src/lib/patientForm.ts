import type { Patient, PatientCreate, PatientPatch, Sex } from '../api/recordTypes';
import { SEXES } from '../api/recordTypes';
import { compareDates, localToday, parseIsoDate, type CalendarDate } from './age';
import { parseNumber } from './sessionForm';

/** Form state: numbers kept as typed text. */
export interface PatientFormValues {
  name: string;
  birth_date: string;
  sex: Sex | '';
  height_m: string;
  mass_kg: string;
  notes: string;
}

export type PatientFormField = keyof PatientFormValues;
export type PatientFormErrors = Partial<Record<PatientFormField, string>>;

export const EMPTY_PATIENT_FORM: PatientFormValues = {
  name: '',
  birth_date: '',
  sex: '',
  height_m: '',
  mass_kg: '',
  notes: '',
};

export const HEIGHT_RANGE_M = [0.5, 2.5] as const;
export const MASS_RANGE_KG = [10, 300] as const;
export const EARLIEST_BIRTH_DATE = '1900-01-01';
export const MAX_NAME_LENGTH = 200;

export function patientToForm(p: Pick<Patient, 'name' | 'birth_date' | 'sex' | 'height_m' | 'mass_kg' | 'notes'>): PatientFormValues {
  return {
    name: p.name,
    birth_date: p.birth_date,
    sex: p.sex,
    height_m: String(p.height_m),
    mass_kg: String(p.mass_kg),
    notes: p.notes ?? '',
  };
}

export function validatePatientForm(
  v: PatientFormValues,
  today: CalendarDate = localToday(),
): { errors: PatientFormErrors; request: PatientCreate | null } {
  const errors: PatientFormErrors = {};
  const name = v.name.trim().replace(/\s+/g, ' ');
  if (!name) errors.name = 'Required';
  else if (name.length > MAX_NAME_LENGTH) errors.name = `At most ${MAX_NAME_LENGTH} characters`;

  const birth = parseIsoDate(v.birth_date);
  if (!v.birth_date.trim()) errors.birth_date = 'Required';
  else if (!birth) errors.birth_date = 'Enter a date as YYYY-MM-DD';
  else if (compareDates(birth, today) > 0) errors.birth_date = 'Cannot be in the future';
  else if (compareDates(birth, parseIsoDate(EARLIEST_BIRTH_DATE)!) < 0) errors.birth_date = 'Check the year';

  if (!(SEXES as readonly string[]).includes(v.sex)) errors.sex = 'Choose one';

  const inRange = (field: 'height_m' | 'mass_kg', [lo, hi]: readonly [number, number], unit: string): number => {
    const r = parseNumber(v[field]);
    if ('error' in r) {
      errors[field] = r.error;
      return Number.NaN;
    }
    if (r.value < lo || r.value > hi) errors[field] = `Must be between ${lo} and ${hi} ${unit}`;
    return r.value;
  };
  const height = inRange('height_m', HEIGHT_RANGE_M, 'm');
  const mass = inRange('mass_kg', MASS_RANGE_KG, 'kg');

  if (Object.keys(errors).length > 0) return { errors, request: null };
  return {
    errors,
    request: {
      name,
      birth_date: v.birth_date.trim(),
      sex: v.sex as Sex,
      height_m: height,
      mass_kg: mass,
      notes: v.notes.trim(),
    },
  };
}

/** Only the fields that differ from the stored patient, for a PATCH. */
export function patientPatch(original: Pick<Patient, keyof PatientCreate>, next: PatientCreate): PatientPatch {
  const patch: PatientPatch = {};
  if (next.name !== original.name) patch.name = next.name;
  if (next.birth_date !== original.birth_date) patch.birth_date = next.birth_date;
  if (next.sex !== original.sex) patch.sex = next.sex;
  if (next.height_m !== original.height_m) patch.height_m = next.height_m;
  if (next.mass_kg !== original.mass_kg) patch.mass_kg = next.mass_kg;
  if ((next.notes ?? '') !== (original.notes ?? '')) patch.notes = next.notes ?? '';
  return patch;
}
