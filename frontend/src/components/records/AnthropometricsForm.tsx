import { useState, type FormEvent } from 'react';
import { errorMessage } from '../../api/client';
import { SEGMENTS, type Anthropometrics } from '../../api/recordTypes';
import {
  anthroToForm,
  SEGMENT_FIELDS,
  validateAnthroForm,
  type AnthroFormErrors,
  type AnthroFormField,
  type AnthroFormValues,
} from '../../lib/limitsForm';
import { Button } from '../Button';
import { Alert } from '../Card';
import { StatusBadge } from '../StatusBadge';

const HEAD: Record<(typeof SEGMENT_FIELDS)[number], string> = {
  length_m: 'Length [m]',
  mass_kg: 'Mass [kg]',
  com_ratio: 'Centre of mass [ratio of length]',
};

/** Segment table (thigh, shank, foot), editable in place. */
export function AnthropometricsForm({
  anthropometrics,
  editable,
  onSave,
}: {
  anthropometrics: Anthropometrics;
  editable: boolean;
  onSave: (segments: Anthropometrics['segments']) => Promise<void>;
}) {
  const [values, setValues] = useState<AnthroFormValues>(() => anthroToForm(anthropometrics));
  const [errors, setErrors] = useState<AnthroFormErrors>({});
  const [serverError, setServerError] = useState<string | null>(null);
  const [saving, setSaving] = useState(false);
  const [saved, setSaved] = useState(false);

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    const { errors: found, segments } = validateAnthroForm(values);
    setErrors(found);
    setSaved(false);
    if (!segments) return;
    setSaving(true);
    setServerError(null);
    try {
      await onSave(segments);
      setSaved(true);
    } catch (err) {
      setServerError(errorMessage(err));
    } finally {
      setSaving(false);
    }
  };

  const edited = anthropometrics.source === 'edited';
  return (
    <form onSubmit={onSubmit} noValidate data-testid="anthro-form">
      <p>
        Source:{' '}
        <StatusBadge
          tone={edited ? 'warning' : 'neutral'}
          label={edited ? 'edited by hand' : anthropometrics.source}
          testId="anthro-source"
        />
        {!edited && <span className="muted"> (estimated from height and mass)</span>}
      </p>
      {serverError && (
        <Alert tone="danger" title="Segments not saved" testId="anthro-error">
          {serverError}
        </Alert>
      )}
      <div className="table-wrap">
        <table className="table table-inputs" data-testid="anthro-table">
          <thead>
            <tr>
              <th scope="col">Segment</th>
              {SEGMENT_FIELDS.map((f) => (
                <th scope="col" key={f}>
                  {HEAD[f]}
                </th>
              ))}
            </tr>
          </thead>
          <tbody>
            {SEGMENTS.map((s) => (
              <tr key={s}>
                <th scope="row">{s}</th>
                {SEGMENT_FIELDS.map((f) => {
                  const key: AnthroFormField = `${s}.${f}`;
                  const err = errors[key];
                  return (
                    <td key={f}>
                      <input
                        className="cell-input"
                        inputMode="decimal"
                        aria-label={`${s} ${HEAD[f]}`}
                        aria-invalid={err ? true : undefined}
                        readOnly={!editable}
                        data-testid={`anthro-${s}-${f}`}
                        value={values[key]}
                        onChange={(e) => {
                          const value = e.target.value;
                          setValues((v) => ({ ...v, [key]: value }));
                          setSaved(false);
                          setErrors((errs) => (errs[key] ? { ...errs, [key]: undefined } : errs));
                        }}
                      />
                      {err && (
                        <div className="field-error" role="alert">
                          {err}
                        </div>
                      )}
                    </td>
                  );
                })}
              </tr>
            ))}
          </tbody>
        </table>
      </div>
      {editable && (
        <div className="form-actions" style={{ marginTop: 'var(--space-4)' }}>
          <Button type="submit" variant="primary" disabled={saving} data-testid="anthro-save">
            {saving ? 'Saving…' : 'Save segments'}
          </Button>
          {saved && (
            <span className="saved-note" role="status" data-testid="anthro-saved">
              Saved
            </span>
          )}
        </div>
      )}
    </form>
  );
}
