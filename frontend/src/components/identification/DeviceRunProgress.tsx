import { useMemo, useState } from 'react';
import { Link } from 'react-router-dom';
import { ApiError, errorMessage } from '../../api/client';
import { identifications, type Identification } from '../../api/identification';
import { useUser } from '../../auth/AuthContext';
import { canStopSessions } from '../../auth/roles';
import {
  anglesText,
  configurationName,
  overallPercent,
  runStatusText,
  runSteps,
  setLegText,
  stepStateText,
  suggestionText,
  type RunStep,
} from '../../lib/deviceRun';
import { sig } from '../../lib/identification';
import { useSessionCommands } from '../../session/useSessionCommands';
import { Button } from '../Button';
import { Alert } from '../Card';
import { StatusBadge, type Tone } from '../StatusBadge';
import { TraceChart, type TraceSeries } from './TraceChart';

const STEP_TONE: Record<RunStep['state'], Tone> = {
  waiting: 'neutral',
  'setting-up': 'warning',
  exciting: 'warning',
  fitting: 'neutral',
  done: 'ok',
  recorded: 'neutral',
  failed: 'danger',
  'not-run': 'neutral',
};

/** On a real rig the run waits here: nothing moves until the therapist says the leg is set to the angles. */
function ConfirmPose({ identificationId, configuration }: { identificationId: number; configuration: string }) {
  const [busy, setBusy] = useState(false);
  const [error, setError] = useState<string | null>(null);
  const confirm = async () => {
    setBusy(true);
    setError(null);
    try {
      await identifications.confirmPose(identificationId);
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
    } finally {
      setBusy(false);
    }
  };
  return (
    <div data-testid="device-confirm-pose">
      <Alert tone="warning" title="Waiting for you: nothing moves until you confirm">
        Set the leg with the angle meter, then confirm to start {configurationName(configuration)}.
      </Alert>
      <Button onClick={confirm} disabled={busy} data-testid="device-confirm-pose-button">
        The leg is set: start {configurationName(configuration)}
      </Button>
      {error && <Alert tone="danger" title="Not confirmed">{error}</Alert>}
    </div>
  );
}

/** Each configuration of the run, in order, with its leg angles, state and (once fitted) fit quality. */
export function StepList({ steps, testId = 'device-steps' }: { steps: RunStep[]; testId?: string }) {
  return (
    <div className="table-wrap">
      <table className="table table-compact device-steps" data-testid={testId}>
        <thead>
          <tr>
            <th scope="col">Step</th>
            <th scope="col">Configuration</th>
            <th scope="col">Leg angles (thigh θ1, knee θ2, ankle θ3)</th>
            <th scope="col">State</th>
            <th scope="col" className="num">Fit [%]</th>
            <th scope="col" className="num">Residual RMS [mm]</th>
          </tr>
        </thead>
        <tbody>
          {steps.map((s) => (
            <tr key={s.index} data-testid={`device-step-${s.index}`} data-state={s.state} data-configuration={s.configuration}
              aria-current={s.current ? 'step' : undefined} className={s.current ? 'row-selected' : undefined}>
              <td>{s.index + 1}</td>
              <td><strong>{s.configuration}</strong></td>
              <td>{s.angles ? anglesText(s.angles) : '—'}</td>
              <td data-testid={`device-step-state-${s.index}`}>
                <StatusBadge tone={STEP_TONE[s.state]} label={stepStateText(s, false)} />
              </td>
              <td className="num" data-testid={`device-step-fit-${s.index}`}>
                {s.quality?.fit_percent != null ? s.quality.fit_percent.toFixed(1) : '—'}
              </td>
              <td className="num">{s.quality ? sig(s.quality.rms_residual_m * 1000, 2) : '—'}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

/**
 * Stop ends the run at whatever step it is (exciting, waiting for the pose, between configurations,
 * fitting): nothing moves after it, the recordings made so far stay. E-STOP acts on the
 * configuration being excited (its session), the only time there is one to e-stop.
 */
function StopControls({ identificationId, sessionId, stopping }: {
  identificationId: number;
  sessionId: string | null;
  stopping: boolean;
}) {
  const mayStop = canStopSessions(useUser());
  const { estop, error: estopError } = useSessionCommands(sessionId ?? '');
  const [pending, setPending] = useState(false);
  const [stopError, setStopError] = useState<string | null>(null);
  const stop = async () => {
    setPending(true);
    setStopError(null);
    try {
      await identifications.stop(identificationId); // the page's poll shows the ended run
    } catch (e) {
      // 409: the run had ended meanwhile (nothing left to stop); the poll shows how.
      if (!(e instanceof ApiError && e.status === 409)) setStopError(`Stop request failed: ${errorMessage(e)}.`);
    } finally {
      setPending(false);
    }
  };
  const error = stopError ?? estopError;
  return (
    <>
      <div className="calib-actions">
        <Button variant="primary" disabled data-testid="btn-start-device-run-running">Running…</Button>
        {mayStop && (
          <Button variant="stop" onClick={() => void stop()} disabled={pending || stopping} data-testid="btn-stop-device-run"
            title="Stop the run now: the excitation stops, nothing more moves, the recordings made so far stay">
            {pending || stopping ? 'Stopping…' : 'Stop'}
          </Button>
        )}
        {/* Never disabled (the house rule); shown while a session runs, the only time the API can e-stop. */}
        {sessionId && (
          <Button variant="estop" onClick={estop} data-testid="btn-estop-device-run">
            E-STOP
          </Button>
        )}
        {sessionId ? (
          <Link to={`/session/${encodeURIComponent(sessionId)}`}>Watch the session live</Link>
        ) : (
          <span className="muted">Nothing moves now. Stop ends the run; the rig&apos;s hardware emergency stop always works.</span>
        )}
      </div>
      {error && <Alert tone="danger" title="Could not stop" testId="device-run-stop-error">{error}</Alert>}
    </>
  );
}

/**
 * A running device identification: what to do with the leg now, the steps, the
 * whole run's progress, the newest force and foot displacement, and the fit
 * quality of each finished configuration as it arrives.
 */
export function DeviceRunProgress({ row, simulated }: { row: Identification; simulated: boolean }) {
  const p = row.progress ?? null;
  const steps = useMemo(() => runSteps(row), [row]);
  const current = steps.find((s) => s.current) ?? null;
  const percent = overallPercent(p);
  const live = p?.live ?? null;
  const chart = useMemo(() => {
    if (!live || live.t_s.length < 2) return null;
    const series: TraceSeries[] = [
      { label: 'foot displacement [mm]', values: live.displacement_m.map((d) => d * 1000), color: '#0b4fc4', width: 2 },
      { label: 'force on the sole [N]', values: live.force_N, color: '#12733a', width: 2, dash: [10, 4], axis: 'right' },
    ];
    return { x: live.t_s, series };
  }, [live]);
  const suggestion = suggestionText(p?.suggestion);
  const settingUp = current && (current.state === 'setting-up' || current.state === 'exciting');
  return (
    <div className="ident-progress device-run" data-testid="device-run-progress" data-stage={p?.stage ?? 'starting'}
      data-overall={p?.overall ?? 0}>
      {current && settingUp && current.angles && (
        <p className="device-set-leg" data-testid="device-set-leg" aria-live="polite">
          <span className="muted">Step {current.index + 1} of {steps.length}, {configurationName(current.configuration)}:</span>{' '}
          <strong>{setLegText(current.angles)}</strong>
          <span className="muted">
            {simulated ? ' (the simulated rig takes the angles itself)' : ' with the angle meter before the excitation starts'}
          </span>
        </p>
      )}
      <div className="ident-progress-track" role="progressbar" aria-label="identification run progress" aria-valuemin={0}
        aria-valuemax={100} aria-valuenow={p ? percent : undefined} data-testid="device-run-bar">
        <div className={p ? 'ident-progress-fill' : 'ident-progress-fill indeterminate'}
          style={{ width: `${p ? Math.max(2, percent) : 30}%` }} />
      </div>
      <p data-testid="device-run-status">
        {runStatusText(row)}
        <span className="muted" data-testid="device-run-percent"> · {percent} % of the run</span>
      </p>
      {p?.stage === 'confirm-pose' && current && <ConfirmPose identificationId={row.id} configuration={current.configuration} />}
      <StopControls identificationId={row.id} sessionId={p?.stage === 'exciting' ? (p.session_id ?? null) : null}
        stopping={!!p?.stopping} />
      <StepList steps={steps} />
      {suggestion && (
        <p data-testid="device-run-suggestion">
          {suggestion}
          <span className="muted"> (after {p?.fitted_records ?? 0} fitted configuration{p?.fitted_records === 1 ? '' : 's'})</span>
        </p>
      )}
      {chart && live && (
        <>
          <h3>
            {live.record === p?.record && p?.stage === 'exciting' ? 'Live' : 'Last seconds recorded'}:{' '}
            {configurationName(live.configuration)}{' '}
            <span className="muted">(step {live.record}; foot displacement solid, force on the sole dashed)</span>
          </h3>
          <TraceChart x={chart.x} series={chart.series} yLabel="displacement [mm]" rightLabel="force [N]" height={220}
            testId="device-live-chart" />
        </>
      )}
    </div>
  );
}
