import { useEffect, useRef, useState } from 'react';
import { Link, useNavigate, useSearchParams } from 'react-router-dom';
import { patients } from '../api/records';
import { useUser } from '../auth/AuthContext';
import { canEditPatients } from '../auth/roles';
import { Alert, Card } from '../components/Card';
import { formatAge } from '../lib/age';
import { formatDateTime } from '../lib/format';
import { useDebounced, useLoad } from '../lib/useLoad';

export const SEARCH_DEBOUNCE_MS = 300;

export function PatientsPage() {
  const user = useUser();
  const navigate = useNavigate();
  const [params, setParams] = useSearchParams();
  const urlQ = params.get('q') ?? '';
  const [text, setText] = useState(urlQ);
  const debounced = useDebounced(text, SEARCH_DEBOUNCE_MS);

  // The URL holds the query (back button, shared links); `sent` is the last one we put there.
  const sent = useRef(urlQ);
  useEffect(() => {
    const q = debounced.trim();
    if (q === sent.current) return;
    sent.current = q;
    setParams(q ? { q } : {}, { replace: true });
  }, [debounced, setParams]);
  // Back / forward changed the URL under us: follow it.
  useEffect(() => {
    if (urlQ === sent.current) return;
    sent.current = urlQ;
    setText(urlQ);
  }, [urlQ]);

  const list = useLoad((signal) => patients.list(urlQ, signal), [urlQ]);
  const rows = list.data;

  return (
    <>
      <div className="page-header">
        <h1>Patients</h1>
        <span className="spacer" />
        {canEditPatients(user) && (
          <Link className="btn btn-primary" to="/patients/new" data-testid="btn-new-patient">
            New patient
          </Link>
        )}
      </div>
      <div className="search-bar">
        <label htmlFor="patients-search" className="search-label">
          Search
        </label>
        <input
          id="patients-search"
          type="search"
          className="search-input"
          placeholder="Name"
          autoComplete="off"
          value={text}
          onChange={(e) => setText(e.target.value)}
          data-testid="patients-search"
        />
        {list.loading && rows !== undefined && <span className="muted">Searching…</span>}
      </div>
      {list.error && (
        <Alert tone="danger" title="Could not load patients" testId="patients-error">
          {list.error}
        </Alert>
      )}
      <Card>
        {rows === undefined ? (
          <p className="muted">{list.error ? 'No patient list.' : 'Loading patients…'}</p>
        ) : rows.length === 0 ? (
          <p className="muted" data-testid="patients-empty">
            {urlQ ? `No patient matches “${urlQ}”.` : 'No patients yet.'}
          </p>
        ) : (
          <div className="table-wrap">
            <table className="table table-rows-link" data-testid="patients-table">
              <thead>
                <tr>
                  <th scope="col">Name</th>
                  <th scope="col">Birth date</th>
                  <th scope="col" className="num">
                    Age
                  </th>
                  <th scope="col">Sex</th>
                  <th scope="col">Updated</th>
                </tr>
              </thead>
              <tbody>
                {rows.map((p) => (
                  <tr key={p.id} data-testid={`patient-row-${p.id}`} onClick={() => navigate(`/patients/${p.id}`)}>
                    <td>
                      <Link to={`/patients/${p.id}`} onClick={(e) => e.stopPropagation()}>
                        {p.name}
                      </Link>
                    </td>
                    <td>
                      <span className="num">{p.birth_date}</span>
                    </td>
                    <td className="num">{formatAge(p.birth_date)}</td>
                    <td>{p.sex}</td>
                    <td className="muted">{formatDateTime(p.updated_at)}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          </div>
        )}
      </Card>
    </>
  );
}
