import { describe, expect, it } from 'vitest';
import { parseIsoDate } from './age';
import { patientPatch, patientToForm, validatePatientForm, type PatientFormValues } from './patientForm';

const today = parseIsoDate('2026-06-15')!;
const form = (over: Partial<PatientFormValues> = {}): PatientFormValues => ({
  name: 'Ann Example',
  birth_date: '1970-03-02',
  sex: 'female',
  height_m: '1.68',
  mass_kg: '64',
  notes: '',
  ...over,
});

describe('validatePatientForm', () => {
  it('builds the request', () => {
    expect(validatePatientForm(form({ name: '  Ann   Example ', notes: ' knee TKA ' }), today)).toEqual({
      errors: {},
      request: { name: 'Ann Example', birth_date: '1970-03-02', sex: 'female', height_m: 1.68, mass_kg: 64, notes: 'knee TKA' },
    });
  });

  it('accepts the range ends and a decimal comma', () => {
    expect(validatePatientForm(form({ height_m: '0.5', mass_kg: '300' }), today).request).not.toBeNull();
    expect(validatePatientForm(form({ height_m: '2,5', mass_kg: '10' }), today).request?.height_m).toBe(2.5);
  });

  it.each([
    ['height_m', '0.49', 'Must be between 0.5 and 2.5 m'],
    ['height_m', '172', 'Must be between 0.5 and 2.5 m'],
    ['height_m', '', 'Required'],
    ['mass_kg', '9.9', 'Must be between 10 and 300 kg'],
    ['mass_kg', '301', 'Must be between 10 and 300 kg'],
    ['mass_kg', 'heavy', 'Enter a number'],
    ['birth_date', '2026-06-16', 'Cannot be in the future'],
    ['birth_date', '1899-12-31', 'Check the year'],
    ['birth_date', '2023-02-29', 'Enter a date as YYYY-MM-DD'],
    ['birth_date', '', 'Required'],
    ['name', '   ', 'Required'],
    ['sex', '', 'Choose one'],
  ] as const)('%s %j → %s', (field, value, message) => {
    const { errors, request } = validatePatientForm(form({ [field]: value }), today);
    expect(request).toBeNull();
    expect(errors[field]).toBe(message);
  });

  it('takes today as a birth date (newborn)', () => {
    expect(validatePatientForm(form({ birth_date: '2026-06-15' }), today).errors).toEqual({});
  });

  it('rejects an over-long name', () => {
    expect(validatePatientForm(form({ name: 'x'.repeat(201) }), today).errors.name).toBe('At most 200 characters');
  });
});

describe('patientPatch', () => {
  const stored = { name: 'Ann Example', birth_date: '1970-03-02', sex: 'female' as const, height_m: 1.68, mass_kg: 64, notes: '' };
  it('sends only what changed', () => {
    const { request } = validatePatientForm({ ...patientToForm(stored), mass_kg: '66.5', notes: 'new' }, today);
    expect(patientPatch(stored, request!)).toEqual({ mass_kg: 66.5, notes: 'new' });
  });
  it('is empty when nothing changed', () => {
    const { request } = validatePatientForm(patientToForm(stored), today);
    expect(patientPatch(stored, request!)).toEqual({});
  });
});
