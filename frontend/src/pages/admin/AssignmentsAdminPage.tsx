import { useMemo, useState } from 'react';
import { Link, useSearchParams } from 'react-router-dom';
import { patients as patientsApi, users as usersApi } from '../../api/records';
import type { Patient, User } from '../../api/recordTypes';
import { Button } from '../../components/Button';
import { Alert, Card } from '../../components/Card';
import { AssignmentsEditor } from '../../components/records/AssignmentsEditor';
import { useDebounced, useLoad } from '../../lib/useLoad';

function names(ids: readonly number[], byId: Map<number, User>): string {
  if (ids.length === 0) return '—';
  return ids.map((id) => byId.get(id)?.display_name || byId.get(id)?.username || `#${id}`).join(', ');
}

export function AssignmentsAdminPage() {
  const [params, setParams] = useSearchParams();
  const selected = /^\d+$/.test(params.get('patient') ?? '') ? Number(params.get('patient')) : null;
  const [q, setQ] = useState('');
  const query = useDebounced(q, 300);
  const list = useLoad((signal) => patientsApi.list(query, signal), [query]);
  const accounts = useLoad((signal) => usersApi.list(signal), []);
  const detail = useLoad(
    (signal) => (selected === null ? Promise.resolve(null) : patientsApi.get(selected, signal)),
    [selected],
  );
  const byId = useMemo(() => new Map((accounts.data ?? []).map((u) => [u.id, u])), [accounts.data]);
  const patient: Patient | null | undefined = detail.data;

  return (
    <div className="grid-2 grid-2-even">
      <Card title="Patients">
        <div className="search-bar">
          <label htmlFor="assign-search" className="search-label">
            Search
          </label>
          <input
            id="assign-search"
            type="search"
            className="search-input"
            value={q}
            onChange={(e) => setQ(e.target.value)}
            data-testid="assign-search"
          />
        </div>
        {list.error && (
          <Alert tone="danger" title="Could not load patients">
            {list.error}
          </Alert>
        )}
        {list.data && (
          <div className="table-wrap">
            <table className="table table-compact" data-testid="assign-patients">
              <thead>
                <tr>
                  <th scope="col">Patient</th>
                  <th scope="col">Therapists</th>
                  <th scope="col" />
                </tr>
              </thead>
              <tbody>
                {list.data.map((p) => (
                  <tr key={p.id} className={p.id === selected ? 'row-selected' : undefined} data-testid={`assign-row-${p.id}`}>
                    <td>
                      <Link to={`/patients/${p.id}`}>{p.name}</Link>
                      <div className="muted">born {p.birth_date}</div>
                    </td>
                    <td>{names(p.therapist_ids, byId)}</td>
                    <td>
                      <Button
                        small
                        variant={p.id === selected ? 'primary' : 'default'}
                        onClick={() => setParams({ patient: String(p.id) })}
                        data-testid={`assign-pick-${p.id}`}
                      >
                        Edit
                      </Button>
                    </td>
                  </tr>
                ))}
                {list.data.length === 0 && (
                  <tr>
                    <td colSpan={3} className="muted">
                      No patients.
                    </td>
                  </tr>
                )}
              </tbody>
            </table>
          </div>
        )}
      </Card>
      <Card title={patient ? `Care team of ${patient.name}` : 'Care team'}>
        {selected === null && <p className="muted">Choose a patient on the left.</p>}
        {detail.error && (
          <Alert tone="danger" title="Could not load the patient">
            {detail.error}
          </Alert>
        )}
        {patient && (
          <AssignmentsEditor
            key={patient.id}
            current={{ therapist_ids: patient.therapist_ids, viewer_ids: patient.viewer_ids ?? [] }}
            onSave={async (next) => {
              await patientsApi.putAssignments(patient.id, next);
              detail.reload();
              list.reload();
            }}
          />
        )}
      </Card>
    </div>
  );
}
