import { Link, useSearchParams } from 'react-router-dom';
import { ApiError } from '../api/client';
import { patients } from '../api/records';
import { useUser } from '../auth/AuthContext';
import { canStartSessions } from '../auth/roles';
import { Alert, Card } from '../components/Card';
import { SelectField } from '../components/Field';
import { formatAge } from '../lib/age';
import { useLoad } from '../lib/useLoad';
import { NewSessionPage } from './NewSessionPage';

/** `?patient=<id>` as a number, or null. */
export function patientParam(params: URLSearchParams): number | null {
  const raw = (params.get('patient') ?? '').trim();
  return /^\d+$/.test(raw) && Number(raw) > 0 ? Number(raw) : null;
}

/** The New session page, with the patient the session is for above it (and passed to it). */
export function NewSessionRoute() {
  const user = useUser();
  const [params, setParams] = useSearchParams();
  const patientId = patientParam(params);
  const patient = useLoad(
    (signal) => (patientId === null ? Promise.resolve(null) : patients.get(patientId, signal)),
    [patientId],
  );
  const choices = useLoad((signal) => (patientId === null ? patients.list('', signal) : Promise.resolve([])), [patientId]);

  const choose = (id: string) => {
    const next = new URLSearchParams(params);
    if (id) next.set('patient', id);
    else next.delete('patient');
    setParams(next, { replace: true });
  };

  const p = patient.data;
  // The page's own header is moved above the patient card by CSS (order), without touching the page.
  return (
    <div className="new-session-layout">
      {!canStartSessions(user) && (
        <Alert tone="warning" title="Your role cannot start sessions">
          Viewers can watch running sessions from the safety bar or the Devices page.
        </Alert>
      )}
      <div className="form">
        <Card className="patient-context">
          {patientId === null ? (
            <div data-testid="session-patient-picker">
              <SelectField
                label="Patient"
                name="patient"
                value=""
                onChange={(e) => choose(e.target.value)}
                data-testid="field-patient"
                error={choices.error ?? undefined}
                hint="Every session belongs to a patient; their limits apply to it."
              >
                <option value="">{choices.loading ? 'Loading…' : 'Choose a patient'}</option>
                {(choices.data ?? []).map((c) => (
                  <option key={c.id} value={c.id}>
                    {c.name} (born {c.birth_date})
                  </option>
                ))}
              </SelectField>
            </div>
          ) : p ? (
            <div className="patient-banner" data-testid="session-patient" data-patient-id={p.id}>
              <div>
                <span className="muted">Session for</span>{' '}
                <Link to={`/patients/${p.id}`}>
                  <strong>{p.name}</strong>
                </Link>{' '}
                <span className="muted">
                  {formatAge(p.birth_date)} · {p.sex}
                </span>
              </div>
              <div className="muted num" data-testid="session-patient-limits">
                Patient limits: stroke {p.limits.stroke_m[0]} to {p.limits.stroke_m[1]} m · force ≤{' '}
                {p.limits.max_interaction_force_N} N
              </div>
              <button type="button" className="linklike" onClick={() => choose('')} data-testid="session-patient-change">
                Change patient
              </button>
            </div>
          ) : patient.error ? (
            <Alert tone="danger" title="Patient not available" testId="session-patient-error">
              {patient.cause instanceof ApiError && patient.cause.status === 404
                ? `There is no patient ${patientId}, or it is not shared with you.`
                : patient.error}{' '}
              <button type="button" className="linklike" onClick={() => choose('')}>
                Choose another
              </button>
            </Alert>
          ) : (
            <p className="muted">Loading patient…</p>
          )}
        </Card>
      </div>
      <NewSessionPage patientId={p ? p.id : null} patientLimits={p?.limits ?? null} />
    </div>
  );
}
