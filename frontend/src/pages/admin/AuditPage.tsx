import { useEffect, useState, type FormEvent } from 'react';
import { Link, useSearchParams } from 'react-router-dom';
import { audit } from '../../api/records';
import { Button } from '../../components/Button';
import { Alert, Card } from '../../components/Card';
import { TextField } from '../../components/Field';
import { StatusBadge } from '../../components/StatusBadge';
import { formatDateTime } from '../../lib/format';
import {
  AUDIT_PAGE_SIZE,
  auditFilterErrors,
  auditFiltersFromParams,
  auditFiltersToParams,
  type AuditFilters,
} from '../../lib/query';
import { useLoad } from '../../lib/useLoad';

/** Actions the server writes today; the field accepts any text (exact match). */
const KNOWN_ACTIONS = [
  'login',
  'login.failed',
  'logout',
  'user.create',
  'user.update',
  'patient.list',
  'patient.create',
  'patient.read',
  'patient.update',
  'patient.limits.update',
  'patient.anthropometrics.update',
  'patient.assignments.update',
  'patient.timeline.read',
  'session.start',
  'session.stop',
  'session.estop',
  'audit.search',
];

function outcomeTone(outcome: string) {
  const o = outcome.toLowerCase();
  if (o === 'ok' || o === 'success' || o === 'allowed' || /^2\d\d$/.test(o)) return 'ok' as const;
  if (o === 'denied' || o === 'failed' || /^[45]\d\d$/.test(o)) return 'warning' as const;
  return 'neutral' as const;
}

export function AuditPage() {
  const [params, setParams] = useSearchParams();
  const { filters, offset } = auditFiltersFromParams(params);
  const applied = JSON.stringify(filters);
  const [draft, setDraft] = useState<AuditFilters>(filters);
  const [errors, setErrors] = useState<Partial<Record<keyof AuditFilters, string>>>({});
  // Back / forward: show the filters of the URL.
  useEffect(() => setDraft(JSON.parse(applied) as AuditFilters), [applied]);

  const page = useLoad((signal) => audit.list(filters, offset, signal), [applied, offset]);

  const go = (f: AuditFilters, off: number) => setParams(auditFiltersToParams(f, off));
  const onSubmit = (e: FormEvent) => {
    e.preventDefault();
    const found = auditFilterErrors(draft);
    setErrors(found);
    if (Object.keys(found).length === 0) go(draft, 0);
  };
  const set = (field: keyof AuditFilters) => (e: { target: { value: string } }) => {
    const value = e.target.value;
    setDraft((d) => ({ ...d, [field]: value }));
    setErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
  };

  const total = page.data?.total ?? 0;
  const entries = page.data?.entries ?? [];
  const first = total === 0 ? 0 : offset + 1;
  const last = offset + entries.length;

  return (
    <>
      <Card title="Filters">
        <form onSubmit={onSubmit} noValidate data-testid="audit-filters">
          <div className="form-row audit-filter-row">
            <TextField label="Actor (username)" name="actor" data-testid="audit-filter-actor" value={draft.actor} onChange={set('actor')} error={errors.actor} autoComplete="off" />
            <TextField
              label="Action"
              name="action"
              list="audit-actions"
              autoComplete="off"
              data-testid="audit-filter-action"
              value={draft.action}
              onChange={set('action')}
              error={errors.action}
            />
            <datalist id="audit-actions">
              {KNOWN_ACTIONS.map((a) => (
                <option key={a} value={a} />
              ))}
            </datalist>
            <TextField label="Patient id" name="patient_id" inputMode="numeric" data-testid="audit-filter-patient" value={draft.patient_id} onChange={set('patient_id')} error={errors.patient_id} />
            <TextField label="Since" name="since" type="datetime-local" data-testid="audit-filter-since" value={draft.since} onChange={set('since')} error={errors.since} />
            <TextField label="Until" name="until" type="datetime-local" data-testid="audit-filter-until" value={draft.until} onChange={set('until')} error={errors.until} />
          </div>
          <div className="form-actions">
            <Button type="submit" variant="primary" data-testid="audit-apply">
              Apply filters
            </Button>
            <Button
              onClick={() => {
                setErrors({});
                go({ actor: '', action: '', patient_id: '', since: '', until: '' }, 0);
              }}
              data-testid="audit-clear"
            >
              Clear
            </Button>
          </div>
        </form>
      </Card>
      <Card
        title={
          <>
            Audit log{' '}
            <span className="muted" data-testid="audit-range">
              {page.data ? `${first}–${last} of ${total}` : ''}
            </span>
          </>
        }
      >
        {page.error && (
          <Alert tone="danger" title="Could not load the audit log" testId="audit-error">
            {page.error}
          </Alert>
        )}
        <div className="table-wrap">
          <table className="table table-compact" data-testid="audit-table">
            <thead>
              <tr>
                <th scope="col">Time</th>
                <th scope="col">Actor</th>
                <th scope="col">Action</th>
                <th scope="col">Target</th>
                <th scope="col">Patient</th>
                <th scope="col">IP</th>
                <th scope="col">Outcome</th>
              </tr>
            </thead>
            <tbody>
              {entries.map((e) => (
                <tr key={e.id} data-testid={`audit-row-${e.id}`}>
                  <td>
                    <span className="num nowrap">{formatDateTime(e.at, true)}</span>
                  </td>
                  <td>
                    <span className="mono">{e.actor_username || '—'}</span>
                    {e.actor_role && <span className="muted"> {e.actor_role}</span>}
                  </td>
                  <td className="mono">{e.action}</td>
                  <td>
                    {e.target_type || '—'}
                    {e.target_id !== null && e.target_id !== '' && <span className="mono"> #{String(e.target_id)}</span>}
                  </td>
                  <td>{e.patient_id !== null ? <Link to={`/patients/${e.patient_id}`}>#{e.patient_id}</Link> : '—'}</td>
                  <td className="mono">{e.ip || '—'}</td>
                  <td>
                    <StatusBadge tone={outcomeTone(e.outcome)} label={e.outcome} />
                  </td>
                </tr>
              ))}
              {page.data && entries.length === 0 && (
                <tr>
                  <td colSpan={7} className="muted">
                    No entries match.
                  </td>
                </tr>
              )}
            </tbody>
          </table>
        </div>
        <div className="pager">
          <Button
            small
            disabled={offset === 0 || page.loading}
            onClick={() => go(filters, Math.max(0, offset - AUDIT_PAGE_SIZE))}
            data-testid="audit-prev"
          >
            ◀ Newer
          </Button>
          <Button
            small
            disabled={last >= total || page.loading}
            onClick={() => go(filters, offset + AUDIT_PAGE_SIZE)}
            data-testid="audit-next"
          >
            Older ▶
          </Button>
        </div>
      </Card>
    </>
  );
}
