import { useEffect, useMemo, useState } from 'react';
import { Link } from 'react-router-dom';
import { calibrations, type CableCalibration } from '../../api/calibration';
import { api, errorMessage } from '../../api/client';
import { useUser } from '../../auth/AuthContext';
import { canStartSessions, canStopSessions } from '../../auth/roles';
import { cableDevices, currentCalibration, formatTorqueNm, jointSeries, progressText } from '../../lib/calibration';
import { formatDateTime } from '../../lib/format';
import { useLoad } from '../../lib/useLoad';
import { Button } from '../Button';
import { Alert, Card } from '../Card';
import { TraceChart, type TraceSeries } from '../identification/TraceChart';
import { StatusBadge, type Tone } from '../StatusBadge';
import '../../styles/identification.css';
import '../../styles/calibration.css';

const radToDeg = (rad: number) => (rad * 180) / Math.PI;

/** Polling period of a running calibration (the bar moves smoothly over 20 s). */
const POLL_MS = 500;

function tone(status: string): Tone {
  return status === 'done' ? 'ok' : status === 'failed' ? 'danger' : 'neutral';
}

/** One calibration with its series; polled while it runs. */
function useCalibration(patientId: number, id: number | null, onEnded: () => void) {
  const [row, setRow] = useState<CableCalibration | null>(null);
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
        const next = await calibrations.get(patientId, id, ctrl.signal, !first);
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

function Progress({ row }: { row: CableCalibration }) {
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
  return (
    <div className="ident-progress" data-testid="calib-progress" data-stage={p?.stage ?? 'starting'}>
      <div className="ident-progress-track" role="progressbar" aria-label="calibration progress" aria-valuemin={0}
        aria-valuemax={100} aria-valuenow={p ? Math.round(p.fraction * 100) : undefined} data-testid="calib-progress-bar">
        <div className="ident-progress-fill" style={{ width: `${Math.max(2, (p?.fraction ?? 0) * 100)}%` }} />
      </div>
      <p data-testid="calib-progress-text">{progressText(p)}</p>
      <div className="calib-actions">
        {canStopSessions(user) && (
          <Button variant="stop" small disabled={busy || p?.stage === 'fitting'} onClick={() => void act('stop')}
            data-testid="calib-stop">
            Stop
          </Button>
        )}
        <Button variant="estop" small disabled={busy || p?.stage === 'fitting'} onClick={() => void act('estop')}
          data-testid="calib-estop">
          E-STOP
        </Button>
        {sessionId && (
          <Link to={`/session/${encodeURIComponent(sessionId)}`} data-testid="calib-live-link">Watch it live</Link>
        )}
        <span className="muted">A stopped run stores no fit.</span>
      </div>
      {error && <Alert tone="danger" title="Could not stop the run">{error}</Alert>}
    </div>
  );
}

function Result({ row }: { row: CableCalibration }) {
  const r = row.result;
  const knee = useMemo(() => {
    if (!r?.series) return null;
    const s = jointSeries(r.series, 'knee');
    const series: TraceSeries[] = [
      { label: 'measured τm knee [N·m]', values: s.measured, color: '#0b4fc4', width: 2 },
      { label: 'fitted τm knee [N·m]', values: s.fitted, color: '#c2410c', width: 2, dash: [8, 4] },
    ];
    return { x: s.x, series };
  }, [r]);
  if (!r) return null;
  return (
    <div data-testid="calib-result">
      <table className="table table-compact" data-testid="calib-errors">
        <thead>
          <tr>
            <th>Joint</th>
            <th className="num">Fit error, held-out motion (RMS)</th>
            <th className="num">Measured τm there (RMS)</th>
            <th className="num">Fit residual, training (RMS)</th>
          </tr>
        </thead>
        <tbody>
          {(['hip', 'knee'] as const).map((j) => (
            <tr key={j}>
              <td>{j}</td>
              <td className="num" data-testid={`calib-heldout-${j}`}>{formatTorqueNm(r.held_out_rms_Nm[j])}</td>
              <td className="num">{formatTorqueNm(r.held_out_measured_rms_Nm[j])}</td>
              <td className="num">{formatTorqueNm(r.training_rms_Nm[j])}</td>
            </tr>
          ))}
        </tbody>
      </table>
      <p className="muted">
        Fitted on the first {r.held_out_from_s.toFixed(1)} s of the {r.duration_s.toFixed(0)} s manoeuvre ({r.n_training} samples),
        checked on the last {(r.duration_s - r.held_out_from_s).toFixed(1)} s ({r.n_held_out} samples).
        {r.tracking_rms_rad && (
          <> Passive tracking of the manoeuvre (RMS): hip {radToDeg(r.tracking_rms_rad.hip).toFixed(1)}°, knee{' '}
            {radToDeg(r.tracking_rms_rad.knee).toFixed(1)}°.</>
        )}{' '}
        {row.relax && (row.relax.asked ? 'The device confirmed the patient was asked to relax.' : row.relax.how)}
      </p>
      {knee && (
        <>
          <h3>Measured vs fitted τm at the knee</h3>
          <TraceChart x={knee.x} series={knee.series} yLabel="τm knee [N·m]" height={220} testId="calib-knee-chart" />
        </>
      )}
    </div>
  );
}

/**
 * The cable robot's calibration for a patient (seed 001, eqs. 17-20): pick a cable
 * robot, run the 20 s passive manoeuvre with the patient relaxed, then the fit's
 * held-out error and measured vs fitted tau_m; active cable sessions use the newest
 * successful one ("not calibrated": they run with tau_m = 0).
 */
export function CableCalibrationCard({ patientId }: { patientId: number }) {
  const user = useUser();
  const history = useLoad((signal) => calibrations.list(patientId, signal), [patientId]);
  const devices = useLoad((signal) => api.listDevices(signal), []);
  const [selectedId, setSelectedId] = useState<number | null>(null);
  const [deviceId, setDeviceId] = useState('');
  const [starting, setStarting] = useState(false);
  const [startError, setStartError] = useState<string | null>(null);
  const rows = history.data ?? [];
  const shownId = selectedId ?? rows[0]?.id ?? null;
  const selected = useCalibration(patientId, shownId, history.reload);
  const cables = cableDevices(devices.data ?? []);
  const current = currentCalibration(rows);
  const running = selected.row?.status === 'running' || rows.some((r) => r.status === 'running');
  const chosen = deviceId || cables[0]?.id || '';

  const start = async () => {
    setStarting(true);
    setStartError(null);
    try {
      const row = await calibrations.start(patientId, chosen);
      setSelectedId(row.id);
      history.reload();
    } catch (err) {
      setStartError(errorMessage(err));
    } finally {
      setStarting(false);
    }
  };

  return (
    <Card title="Calibrate cable robot" className="calib-card">
      <p data-testid="calib-current">
        {current ? (
          <>
            <StatusBadge tone="ok" label="calibrated" /> #{current.id}, {formatDateTime(current.created_at)} on {current.device_id}
            {current.held_out_rms_Nm && (
              <span className="muted"> · held-out error hip {formatTorqueNm(current.held_out_rms_Nm.hip)}, knee{' '}
                {formatTorqueNm(current.held_out_rms_Nm.knee)}</span>
            )}
            <span className="muted"> · active cable sessions use it</span>
          </>
        ) : (
          <>
            <StatusBadge tone="warning" label="not calibrated" /> <span className="muted">cable sessions estimate the
              patient's torque with τm = 0</span>
          </>
        )}
      </p>
      {canStartSessions(user) && (
        <div className="calib-start">
          <p className="muted">
            Ask the patient to relax: the robot moves the leg through 10 cycles of hip and knee flexion (20 s, passive), then
            fits the innate joint torques τm.
          </p>
          <label>
            Cable robot{' '}
            <select value={chosen} onChange={(e) => setDeviceId(e.target.value)} data-testid="calib-device"
              disabled={cables.length === 0}>
              {cables.length === 0 && <option value="">no cable robot online</option>}
              {cables.map((d) => (
                <option key={d.id} value={d.id}>{d.id}{d.busy_session_id ? ' (busy)' : ''}</option>
              ))}
            </select>
          </label>{' '}
          <Button variant="primary" onClick={() => void start()} disabled={!chosen || starting || running}
            data-testid="calib-start">
            {starting ? 'Starting…' : 'Start calibration'}
          </Button>
          {startError && <Alert tone="danger" title="The calibration did not start" testId="calib-start-error">{startError}</Alert>}
        </div>
      )}
      {selected.error && <Alert tone="danger" title="Could not load the calibration">{selected.error}</Alert>}
      {selected.row && (
        <div data-testid="calib-selected" data-status={selected.row.status} data-id={selected.row.id}>
          <h3>
            Calibration #{selected.row.id} <StatusBadge tone={tone(selected.row.status)} label={selected.row.status} />{' '}
            <span className="muted">{formatDateTime(selected.row.created_at)} · {selected.row.device_id}</span>
          </h3>
          {selected.row.status === 'running' && <Progress row={selected.row} />}
          {selected.row.status === 'failed' && (
            <Alert tone="danger" title="The calibration failed (no fit stored)" testId="calib-failed">{selected.row.error}</Alert>
          )}
          {selected.row.status === 'done' && <Result row={selected.row} />}
        </div>
      )}
      {history.error && <Alert tone="danger" title="Could not load the calibrations">{history.error}</Alert>}
      {rows.length > 0 && (
        <table className="table table-compact table-rows-link" data-testid="calib-list">
          <thead>
            <tr><th>Started</th><th>Device</th><th className="num">Held-out error, knee</th><th>Status</th></tr>
          </thead>
          <tbody>
            {rows.map((r) => (
              <tr key={r.id} data-testid={`calib-row-${r.id}`} aria-selected={r.id === shownId}
                className={r.id === shownId ? 'selected' : undefined} onClick={() => setSelectedId(r.id)}>
                <td><button type="button" className="link-button" onClick={() => setSelectedId(r.id)}>{formatDateTime(r.created_at)}</button></td>
                <td>{r.device_id}</td>
                <td className="num">{formatTorqueNm(r.held_out_rms_Nm?.knee)}</td>
                <td><StatusBadge tone={tone(r.status)} label={r.status} /></td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </Card>
  );
}
