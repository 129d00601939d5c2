import { useState, type FormEvent } from 'react';
import { errorMessage } from '../../api/client';
import { JOINTS, type Limits } from '../../api/recordTypes';
import {
  DEVICE_MAX_FORCE_N,
  DEVICE_MAX_TORQUE_NM,
  DEVICE_STROKE_M,
  limitsToForm,
  validateLimitsForm,
  type LimitsFormErrors,
  type LimitsFormField,
  type LimitsFormValues,
} from '../../lib/limitsForm';
import { Button } from '../Button';
import { Alert } from '../Card';
import { TextField } from '../Field';

const JOINT_LABEL = { hip: 'Hip', knee: 'Knee', ankle: 'Ankle' } as const;

/** Clinical limits of one patient: ROM per joint, force / torque caps, pain threshold, stroke range. */
export function LimitsForm({
  limits,
  editable,
  onSave,
}: {
  limits: Limits;
  editable: boolean;
  onSave: (limits: Limits) => Promise<void>;
}) {
  const [values, setValues] = useState<LimitsFormValues>(() => limitsToForm(limits));
  const [errors, setErrors] = useState<LimitsFormErrors>({});
  const [serverError, setServerError] = useState<string | null>(null);
  const [saving, setSaving] = useState(false);
  const [saved, setSaved] = useState(false);

  const input = (field: LimitsFormField, label: string, unit?: string, hint?: string) => (
    <TextField
      label={label}
      unit={unit}
      name={field}
      inputMode="decimal"
      readOnly={!editable}
      data-testid={`limits-${field}`}
      value={values[field]}
      onChange={(e) => {
        const value = e.target.value;
        setValues((v) => ({ ...v, [field]: value }));
        setSaved(false);
        setErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
      }}
      error={errors[field]}
      hint={hint}
    />
  );

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    const { errors: found, limits: next } = validateLimitsForm(values);
    setErrors(found);
    setSaved(false);
    if (!next) return;
    setSaving(true);
    setServerError(null);
    try {
      await onSave(next);
      setSaved(true);
    } catch (err) {
      setServerError(errorMessage(err));
    } finally {
      setSaving(false);
    }
  };

  return (
    <form onSubmit={onSubmit} noValidate data-testid="limits-form">
      {serverError && (
        <Alert tone="danger" title="Limits not saved" testId="limits-error">
          {serverError}
        </Alert>
      )}
      <fieldset>
        <legend>Range of motion [°]</legend>
        {JOINTS.map((j) => (
          <div className="form-row range-row" key={j}>
            {input(`${j}_min`, `${JOINT_LABEL[j]} min`, '°')}
            {input(`${j}_max`, `${JOINT_LABEL[j]} max`, '°')}
          </div>
        ))}
      </fieldset>
      <fieldset>
        <legend>Caps</legend>
        <div className="form-row">
          {input('max_force', 'Max interaction force', 'N', `Device: ${DEVICE_MAX_FORCE_N} N`)}
          {input('max_torque', 'Max joint torque', 'N·m', `Device: ${DEVICE_MAX_TORQUE_NM} N·m`)}
          {input('pain_threshold', 'Pain threshold', '0–10', 'Stop above this rating')}
        </div>
      </fieldset>
      <fieldset>
        <legend>Pneumatic rig stroke [m]</legend>
        <div className="form-row">
          {input('stroke_min', 'Stroke min', 'm', `Device: −${DEVICE_STROKE_M} m`)}
          {input('stroke_max', 'Stroke max', 'm', `Device: ${DEVICE_STROKE_M} m`)}
        </div>
      </fieldset>
      {editable && (
        <div className="form-actions">
          <Button type="submit" variant="primary" disabled={saving} data-testid="limits-save">
            {saving ? 'Saving…' : 'Save limits'}
          </Button>
          {saved && (
            <span className="saved-note" role="status" data-testid="limits-saved">
              Saved
            </span>
          )}
        </div>
      )}
    </form>
  );
}
