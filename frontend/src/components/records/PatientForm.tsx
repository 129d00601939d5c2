import { useState, type FormEvent } from 'react';
import { ApiError, errorMessage, fieldErrorsFrom422 } from '../../api/client';
import { SEXES, type PatientCreate } from '../../api/recordTypes';
import { formatIsoDate, localToday } from '../../lib/age';
import {
  HEIGHT_RANGE_M,
  MASS_RANGE_KG,
  validatePatientForm,
  type PatientFormErrors,
  type PatientFormField,
  type PatientFormValues,
} from '../../lib/patientForm';
import { Button } from '../Button';
import { Alert } from '../Card';
import { SelectField, TextAreaField, TextField } from '../Field';

const FIELDS: readonly PatientFormField[] = ['name', 'birth_date', 'sex', 'height_m', 'mass_kg', 'notes'];

/**
 * Demographics form, for a new patient and for editing one. `onSave` gets the
 * validated request; a thrown 422 is shown next to the fields it names.
 */
export function PatientForm({
  initial,
  onSave,
  submitLabel,
  onDirtyChange,
}: {
  initial: PatientFormValues;
  onSave: (request: PatientCreate) => Promise<void>;
  submitLabel: string;
  onDirtyChange?: (dirty: boolean) => void;
}) {
  const [values, setValues] = useState(initial);
  const [errors, setErrors] = useState<PatientFormErrors>({});
  const [serverError, setServerError] = useState<string | null>(null);
  const [saving, setSaving] = useState(false);
  const [saved, setSaved] = useState(false);
  const today = formatIsoDate(localToday());

  const set = (field: PatientFormField) => (e: { target: { value: string } }) => {
    const value = e.target.value;
    setValues((v) => {
      const next = { ...v, [field]: value };
      onDirtyChange?.(FIELDS.some((f) => next[f] !== initial[f]));
      return next;
    });
    setSaved(false);
    setErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
  };

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    const { errors: found, request } = validatePatientForm(values);
    setErrors(found);
    setSaved(false);
    if (!request) return;
    setSaving(true);
    setServerError(null);
    try {
      await onSave(request);
      setSaved(true);
      onDirtyChange?.(false);
    } catch (err) {
      if (err instanceof ApiError && err.status === 422) {
        const mapped = fieldErrorsFrom422(err.body, FIELDS);
        const marked = Object.keys(mapped.fields).length > 0;
        setErrors(mapped.fields);
        setServerError(mapped.rest.length ? mapped.rest.join('; ') : marked ? 'Check the marked fields.' : err.message);
      } else {
        setServerError(errorMessage(err));
      }
    } finally {
      setSaving(false);
    }
  };

  return (
    <form onSubmit={onSubmit} noValidate data-testid="patient-form">
      {serverError && (
        <Alert tone="danger" title="Not saved" testId="patient-form-error">
          {serverError}
        </Alert>
      )}
      <div className="form-row form-row-tight">
        <TextField
          label="Name"
          name="name"
          autoComplete="off"
          data-testid="patient-form-name"
          value={values.name}
          onChange={set('name')}
          error={errors.name}
        />
        <TextField
          label="Birth date"
          name="birth_date"
          type="date"
          max={today}
          min="1900-01-01"
          data-testid="patient-form-birth_date"
          value={values.birth_date}
          onChange={set('birth_date')}
          error={errors.birth_date}
        />
        <SelectField
          label="Sex"
          name="sex"
          data-testid="patient-form-sex"
          value={values.sex}
          onChange={set('sex')}
          error={errors.sex}
        >
          <option value="">Choose</option>
          {SEXES.map((s) => (
            <option key={s} value={s}>
              {s}
            </option>
          ))}
        </SelectField>
      </div>
      <div className="form-row">
        <TextField
          label="Height"
          unit="m"
          name="height_m"
          inputMode="decimal"
          data-testid="patient-form-height_m"
          value={values.height_m}
          onChange={set('height_m')}
          error={errors.height_m}
          hint={`${HEIGHT_RANGE_M[0]}–${HEIGHT_RANGE_M[1]} m, e.g. 1.72`}
        />
        <TextField
          label="Mass"
          unit="kg"
          name="mass_kg"
          inputMode="decimal"
          data-testid="patient-form-mass_kg"
          value={values.mass_kg}
          onChange={set('mass_kg')}
          error={errors.mass_kg}
          hint={`${MASS_RANGE_KG[0]}–${MASS_RANGE_KG[1]} kg`}
        />
      </div>
      <TextAreaField
        label="Notes"
        name="notes"
        rows={3}
        data-testid="patient-form-notes"
        value={values.notes}
        onChange={set('notes')}
        error={errors.notes}
      />
      <div className="form-actions">
        <Button type="submit" variant="primary" disabled={saving} data-testid="patient-save">
          {saving ? 'Saving…' : submitLabel}
        </Button>
        {saved && (
          <span className="saved-note" role="status" data-testid="patient-saved">
            Saved
          </span>
        )}
      </div>
    </form>
  );
}
