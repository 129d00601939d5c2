import { useEffect, useState } from 'react';
import { Link, useParams, useSearchParams } from 'react-router-dom';
import { ApiError, errorMessage } from '../api/client';
import { identifications, type Identification } from '../api/identification';
import { patients } from '../api/records';
import { useUser } from '../auth/AuthContext';
import { canStartSessions } from '../auth/roles';
import { Alert, Card } from '../components/Card';
import { DeviceRunCard } from '../components/identification/DeviceRunCard';
import { DeviceRunProgress } from '../components/identification/DeviceRunProgress';
import { DeviceRunDone, DeviceRunFailed } from '../components/identification/DeviceRunResult';
import { EquivalentTable, FitSummary, FootModelTable, RecordFits } from '../components/identification/FitResult';
import { HistoryChart } from '../components/identification/HistoryChart';
import { ParameterTable } from '../components/identification/ParameterTable';
import { RigRunForm, UploadForm } from '../components/identification/RunForms';
import { RunProgress } from '../components/identification/RunProgress';
import { StatusBadge, type Tone } from '../components/StatusBadge';
import { sourceLabel } from '../lib/deviceRun';
import { formatDateTime } from '../lib/format';
import { useLoad } from '../lib/useLoad';
import '../styles/identification.css';

/** Polling period of a running identification. */
const POLL_MS = 1000;

/** The selected identification, with its traces; polled every second while it runs. */
function useIdentification(id: number | null, onEnded: () => void) {
  const [row, setRow] = useState<Identification | null>(null);
  const [error, setError] = useState<string | null>(null);
  useEffect(() => {
    setRow(null);
    setError(null);
    if (id === null) return;
    const ctrl = new AbortController();
    let timer: ReturnType<typeof setTimeout> | undefined;
    let first = true;
    const run = async () => {
      try {
        const next = await identifications.get(id, ctrl.signal, !first);
        if (ctrl.signal.aborted) return;
        setRow(next);
        setError(null);
        if (next.status === 'running') timer = setTimeout(run, POLL_MS);
        else if (!first) onEnded();
      } catch (err) {
        if (ctrl.signal.aborted) return;
        setError(errorMessage(err));
        timer = setTimeout(run, POLL_MS * 3);
      }
      first = false;
    };
    void run();
    return () => {
      ctrl.abort();
      clearTimeout(timer);
    };
    // onEnded is a fresh closure per render; the poll must not restart for it.
  }, [id]);
  return { row, error };
}

function statusTone(status: string): Tone {
  return status === 'done' ? 'ok' : status === 'failed' ? 'danger' : 'neutral';
}

function Selected({ row, progressAbove }: { row: Identification; progressAbove: boolean }) {
  const result = row.result;
  const rig = result?.rig;
  const device = row.source === 'device';
  return (
    <div data-testid="ident-selected" data-status={row.status} data-id={row.id}>
      <dl className="kv-inline">
        <div>
          <dt>Status</dt>
          <dd data-testid="ident-status">
            <StatusBadge tone={statusTone(row.status)} label={row.status} />
          </dd>
        </div>
        <div>
          <dt>Started</dt>
          <dd>{formatDateTime(row.created_at)}</dd>
        </div>
        <div>
          <dt>Source</dt>
          <dd data-testid="ident-source">{row.source === 'upload' ? 'uploaded records' : sourceLabel(row)}</dd>
        </div>
        <div>
          <dt>Configurations</dt>
          <dd data-testid="ident-configurations">{row.configurations.join(', ') || '—'}</dd>
        </div>
      </dl>
      {row.status === 'running' && !device && <RunProgress row={row} />}
      {row.status === 'running' && device && (progressAbove ? (
        <p className="muted" data-testid="ident-running-above">
          Running on the rig: follow the steps in “Identify on the rig” above. The result shows here when the last
          configuration is fitted.
        </p>
      ) : (
        <DeviceRunProgress row={row} simulated={false} />
      ))}
      {row.status === 'failed' && (
        <Alert tone="danger" title="The identification failed" testId="ident-failed">
          {row.error}
        </Alert>
      )}
      {row.status === 'failed' && device && <DeviceRunFailed row={row} />}
      {row.status === 'done' && result && (
        <div data-testid="ident-result">
          <FitSummary result={result} />
          {result.unidentifiable.length > 0 && (
            <Alert tone="warning" title={`Not identifiable from these records: ${result.unidentifiable.join(', ')}`}
              testId="ident-unidentifiable-alert">
              Their data-only relative error is above {Math.round(result.unidentifiable_threshold_rel_std * 100)} %: a value that
              fits the output is not evidence. Record more configurations (the suggestion below) or longer records.
            </Alert>
          )}
          <h3>Joint parameters</h3>
          <ParameterTable result={result} />
          {device && <DeviceRunDone row={row} />}
          {result.equivalent_by_configuration && <EquivalentTable rows={result.equivalent_by_configuration} />}
          <FootModelTable result={result} />
          {rig && rig.suggestions.length > 0 && (
            <p data-testid="ident-suggestion">
              Suggested next configuration: <strong>{rig.suggestions[rig.suggestions.length - 1]!.configuration}</strong>
              {rig.suggestions[rig.suggestions.length - 1]!.worst_parameter && (
                <span className="muted"> (most reduces the worst uncertainty, {rig.suggestions[rig.suggestions.length - 1]!.worst_parameter})</span>
              )}
            </p>
          )}
          <h3>Measured vs predicted displacement</h3>
          <RecordFits records={result.fit.records ?? []} />
        </div>
      )}
    </div>
  );
}

export function IdentificationPage() {
  const { id: rawId = '' } = useParams();
  const patientId = /^\d+$/.test(rawId) ? Number(rawId) : null;
  const user = useUser();
  const [search, setSearch] = useSearchParams();
  const patient = useLoad(
    (signal) => (patientId === null ? Promise.reject(new ApiError(404, 'Not a patient id')) : patients.get(patientId, signal)),
    [patientId],
  );
  const history = useLoad(
    (signal) => (patientId === null ? Promise.resolve([] as Identification[]) : identifications.list(patientId, signal)),
    [patientId],
  );
  const rawSelected = search.get('id');
  const selectedId = rawSelected && /^\d+$/.test(rawSelected) ? Number(rawSelected) : (history.data?.[0]?.id ?? null);
  const selected = useIdentification(selectedId, history.reload);
  const select = (id: number) => setSearch({ id: String(id) }, { replace: false });
  const running = selected.row?.status === 'running';
  const deviceRun = selected.row?.source === 'device' ? selected.row : null;
  const otherDeviceRun =
    history.data?.find((r) => r.source === 'device' && r.status === 'running' && r.id !== selectedId) ?? null;

  if (!patient.data) {
    if (patient.error) {
      return (
        <>
          <h1>Identification</h1>
          <Alert tone="danger" title="Patient not found" testId="ident-error">
            {patient.error} <Link to="/patients">Back to patients</Link>
          </Alert>
        </>
      );
    }
    return <p className="muted">Loading…</p>;
  }
  const p = patient.data;
  const onStarted = (row: Identification) => {
    history.reload();
    select(row.id);
  };

  return (
    <div data-testid="ident-page">
      <div className="page-header">
        <h1>Leg identification</h1>
        <span className="muted patient-sub">
          <Link to={`/patients/${p.id}`} data-testid="ident-patient-name">{p.name}</Link> · joint stiffness, damping and inertia
          (3-DOF leg, seed 003)
        </span>
      </div>
      {canStartSessions(user) ? (
        <>
          <DeviceRunCard patientId={p.id} run={deviceRun} otherRun={otherDeviceRun} disabled={running && !deviceRun}
            onStarted={onStarted} onFollow={select} />
          <div className="grid-2 grid-2-even ident-grid">
            <Card title="Run on the simulated rig">
              <RigRunForm patientId={p.id} disabled={running} onStarted={onStarted} />
            </Card>
            <Card title="Upload recorded records">
              <UploadForm patientId={p.id} disabled={running} onStarted={onStarted} />
            </Card>
          </div>
        </>
      ) : (
        <p className="muted">Only therapists and administrators identify; you can read the results.</p>
      )}
      <Card title="Result">
        {selected.error && <Alert tone="danger" title="Could not load the identification">{selected.error}</Alert>}
        {selectedId === null && <p className="muted">Start a run or upload records: the fit shows here.</p>}
        {selected.row && <Selected row={selected.row} progressAbove={canStartSessions(user)} />}
      </Card>
      <Card title="History across visits (± 2σ)">
        {history.error && <Alert tone="danger" title="Could not load the history">{history.error}</Alert>}
        <HistoryChart rows={history.data ?? []} />
        {history.data && history.data.length > 0 && (
          <table className="table table-compact table-rows-link" data-testid="ident-history-list">
            <thead>
              <tr><th>Started</th><th>Source</th><th>Configurations</th><th>Status</th></tr>
            </thead>
            <tbody>
              {history.data.map((r) => (
                <tr key={r.id} data-testid={`ident-row-${r.id}`} data-source={r.source} aria-selected={r.id === selectedId}
                  className={r.id === selectedId ? 'selected' : undefined} onClick={() => select(r.id)}>
                  <td><button type="button" className="link-button" onClick={() => select(r.id)}>{formatDateTime(r.created_at)}</button></td>
                  <td>{sourceLabel(r)}</td>
                  <td>{r.configurations.join(', ')}</td>
                  <td><StatusBadge tone={statusTone(r.status)} label={r.status} /></td>
                </tr>
              ))}
            </tbody>
          </table>
        )}
      </Card>
    </div>
  );
}
