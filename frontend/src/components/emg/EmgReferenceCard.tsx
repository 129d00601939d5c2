import { useEffect, useState } from 'react';
import { Link } from 'react-router-dom';
import { api, errorMessage } from '../../api/client';
import { emgReferences, type EmgReference } from '../../api/emgReference';
import { useUser } from '../../auth/AuthContext';
import { canStartSessions, canStopSessions } from '../../auth/roles';
import { muscleLabel } from '../../lib/emgLive';
import { cueText, currentReference, kneeDevices, microvolts, referenceMuscles } from '../../lib/emgReference';
import { formatDateTime } from '../../lib/format';
import { useLoad } from '../../lib/useLoad';
import { Button } from '../Button';
import { Alert, Card } from '../Card';
import { StatusBadge, type Tone } from '../StatusBadge';
import '../../styles/identification.css';
import '../../styles/calibration.css';
import '../../styles/emgReference.css';

/** Polling period of a running trial (the cue changes within 8 s). */
const POLL_MS = 400;

function tone(status: string): Tone {
  return status === 'done' ? 'ok' : status === 'failed' ? 'danger' : 'neutral';
}

/** One trial, polled while it runs; ``onEnded`` when it stops running. */
function useTrial(patientId: number, id: number | null, onEnded: () => void) {
  const [row, setRow] = useState<EmgReference | null>(null);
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
        const next = await emgReferences.get(patientId, id, ctrl.signal, !first);
        if (ctrl.signal.aborted) return;
        setRow(next);
        setError(null);
        if (next.status === 'running') timer = setTimeout(run, POLL_MS);
        else if (!first) onEnded();
      } catch (err) {
        if (ctrl.signal.aborted) return;
        setError(errorMessage(err));
        timer = setTimeout(run, POLL_MS * 4);
      }
      first = false;
    };
    void run();
    return () => {
      ctrl.abort();
      clearTimeout(timer);
    };
    // onEnded is a fresh closure per render; the poll must not restart for it.
  }, [patientId, id]);
  return { row, error };
}

function Progress({ row }: { row: EmgReference }) {
  const user = useUser();
  const p = row.progress ?? null;
  const [busy, setBusy] = useState(false);
  const [error, setError] = useState<string | null>(null);
  const sessionId = row.session_id ?? p?.session_id ?? null;
  const act = async (what: 'stop' | 'estop') => {
    if (!sessionId) return;
    setBusy(true);
    setError(null);
    try {
      await (what === 'stop' ? api.stopSession(sessionId) : api.estopSession(sessionId));
    } catch (err) {
      setError(errorMessage(err));
    } finally {
      setBusy(false);
    }
  };
  const computing = p?.stage === 'computing';
  return (
    <div className="ident-progress" data-testid="mvc-progress" data-stage={p?.stage ?? 'starting'}>
      <div className="ident-progress-track" role="progressbar" aria-label="reference contraction progress" aria-valuemin={0}
        aria-valuemax={100} aria-valuenow={p ? Math.round(p.fraction * 100) : undefined}>
        <div className="ident-progress-fill" style={{ width: `${Math.max(2, (p?.fraction ?? 0) * 100)}%` }} />
      </div>
      <p className={p?.stage === 'contract' ? 'mvc-cue mvc-cue-push' : 'mvc-cue'} data-testid="mvc-cue" aria-live="assertive">
        <strong>{cueText(p)}</strong>
      </p>
      <div className="calib-actions">
        {canStopSessions(user) && (
          <Button variant="stop" small disabled={busy || computing} onClick={() => void act('stop')} data-testid="mvc-stop">
            Stop
          </Button>
        )}
        <Button variant="estop" small disabled={busy || computing} onClick={() => void act('estop')} data-testid="mvc-estop">
          E-STOP
        </Button>
        {sessionId && <Link to={`/session/${encodeURIComponent(sessionId)}`}>Watch it live</Link>}
        <span className="muted">A stopped trial stores no reference.</span>
      </div>
      {error && <Alert tone="danger" title="Could not stop the trial">{error}</Alert>}
    </div>
  );
}

function LevelsTable({ row }: { row: EmgReference }) {
  const muscles = referenceMuscles(row.mvc_V);
  return (
    <table className="table table-compact mvc-levels" data-testid="mvc-levels">
      <thead>
        <tr>
          <th scope="col">Muscle</th>
          <th scope="col" className="num">MVC, mean envelope [µV]</th>
          <th scope="col" className="num">RMS at MVC [µV]</th>
        </tr>
      </thead>
      <tbody>
        {muscles.map((m) => (
          <tr key={m} data-testid={`mvc-level-${m}`}>
            <th scope="row">{muscleLabel(m)}</th>
            <td className="num">{microvolts(row.mvc_V?.[m])}</td>
            <td className="num">{microvolts(row.mvc_rms_V?.[m])}</td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}

/**
 * A patient's EMG reference contraction (MVC) on the knee exoskeleton: the one in
 * use (per-muscle levels in µV), and a button to record one on an online knee
 * exoskeleton (8 s: relax, push as hard as possible for 4 s, relax). Later knee
 * sessions show their EMG in %MVC; those without a reference recorded before them
 * stay in µV.
 */
export function EmgReferenceCard({ patientId }: { patientId: number }) {
  const user = useUser();
  const history = useLoad((signal) => emgReferences.list(patientId, signal), [patientId]);
  const devices = useLoad((signal) => api.listDevices(signal), []);
  const [trialId, setTrialId] = useState<number | null>(null);
  const [deviceId, setDeviceId] = useState('');
  const [starting, setStarting] = useState(false);
  const [startError, setStartError] = useState<string | null>(null);
  const rows = history.data ?? [];
  const newest = rows[0] ?? null;
  const shownId = trialId ?? (newest && newest.status !== 'done' ? newest.id : null);
  const trial = useTrial(patientId, shownId, history.reload);
  const current = currentReference(rows);
  const knees = kneeDevices(devices.data ?? []);
  const chosen = deviceId || knees[0]?.id || '';
  const running = trial.row?.status === 'running' || rows.some((r) => r.status === 'running');

  const start = async () => {
    setStarting(true);
    setStartError(null);
    try {
      const row = await emgReferences.start(patientId, chosen || undefined);
      setTrialId(row.id);
      history.reload();
    } catch (err) {
      setStartError(errorMessage(err));
      devices.reload();
    } finally {
      setStarting(false);
    }
  };

  return (
    <Card title="EMG reference (MVC)" className="mvc-card">
      <div data-testid="mvc-current">
        {current ? (
          <>
            <p>
              <StatusBadge tone="ok" label="reference recorded" /> #{current.id},{' '}
              {formatDateTime(current.finished_at ?? current.created_at)} on {current.device_id}
              <span className="muted"> · knee sessions started after it show EMG in %MVC</span>
            </p>
            <LevelsTable row={current} />
          </>
        ) : (
          <p>
            <StatusBadge tone="warning" label="no reference" />{' '}
            <span className="muted">knee sessions show EMG in µV, not normalised</span>
          </p>
        )}
      </div>
      {canStartSessions(user) && (
        <div className="calib-start">
          <p className="muted">
            The exoskeleton holds the knee bent; when the card says PUSH, the patient straightens the knee as hard as they
            can for 4 s. The reference per muscle is the highest 0.5 s of the EMG envelope.
          </p>
          <label>
            Knee exoskeleton{' '}
            <select value={chosen} onChange={(e) => setDeviceId(e.target.value)} data-testid="mvc-device"
              disabled={knees.length === 0}>
              {knees.length === 0 && <option value="">no knee exoskeleton online</option>}
              {knees.map((d) => (
                <option key={d.id} value={d.id}>{d.id}{d.busy_session_id ? ' (busy)' : ''}</option>
              ))}
            </select>
          </label>{' '}
          <Button variant="primary" onClick={() => void start()} disabled={starting || running} data-testid="mvc-start">
            {starting ? 'Starting…' : 'Record reference contraction'}
          </Button>
          {knees.length === 0 && !devices.loading && (
            <p className="muted" data-testid="mvc-no-device">
              No knee exoskeleton is online: switch one on (or start its simulator) to record a reference.
            </p>
          )}
          {startError && <Alert tone="danger" title="The reference contraction did not start" testId="mvc-start-error">{startError}</Alert>}
        </div>
      )}
      {trial.error && <Alert tone="danger" title="Could not load the trial">{trial.error}</Alert>}
      {trial.row && trial.row.status !== 'done' && (
        <div data-testid="mvc-trial" data-status={trial.row.status} data-id={trial.row.id}>
          <h3>
            Trial #{trial.row.id} <StatusBadge tone={tone(trial.row.status)} label={trial.row.status} />{' '}
            <span className="muted">{formatDateTime(trial.row.created_at)} · {trial.row.device_id}</span>
          </h3>
          {trial.row.status === 'running' && <Progress row={trial.row} />}
          {trial.row.status === 'failed' && (
            <Alert tone="danger" title="No reference stored" testId="mvc-failed">{trial.row.error}</Alert>
          )}
        </div>
      )}
      {history.error && <Alert tone="danger" title="Could not load the references">{history.error}</Alert>}
      {rows.length > 1 && (
        <table className="table table-compact" data-testid="mvc-list">
          <thead>
            <tr><th>Started</th><th>Device</th><th>Status</th></tr>
          </thead>
          <tbody>
            {rows.map((r) => (
              <tr key={r.id} data-testid={`mvc-row-${r.id}`}>
                <td>{formatDateTime(r.created_at)}</td>
                <td>{r.device_id}</td>
                <td><StatusBadge tone={tone(r.status)} label={r.status} /></td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </Card>
  );
}
