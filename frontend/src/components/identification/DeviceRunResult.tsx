import { Link } from 'react-router-dom';
import type { DeviceRunInfo, Identification } from '../../api/identification';
import { anglesOf, anglesText, configurationName, runSessionIds, runSteps } from '../../lib/deviceRun';
import { sig } from '../../lib/identification';
import { Disclosure } from '../Disclosure';
import { StepList } from './DeviceRunProgress';

/** Where a finished session is reviewed. */
export function sessionReviewPath(sessionId: string): string {
  return `/sessions/${encodeURIComponent(sessionId)}/review`;
}

/** The run's sessions, one per configuration, each linked to its review. */
export function RunSessions({ row, title }: { row: Identification; title: string }) {
  const ids = runSessionIds(row);
  return (
    <div data-testid="device-run-sessions">
      <h3>{title}</h3>
      {ids.length === 0 ? (
        <p className="muted">No session was started: nothing moved.</p>
      ) : (
        <ol className="device-sessions">
          {ids.map((id, i) => {
            const label = row.configurations[i];
            return (
              <li key={id}>
                <Link to={sessionReviewPath(id)} data-testid={`device-run-session-${i}`}>
                  Review {label ? configurationName(label) : `session ${i + 1}`}
                </Link>{' '}
                <span className="muted mono">{id.slice(0, 8)}</span>
              </li>
            );
          })}
        </ol>
      )}
    </div>
  );
}

/** Per configuration: its angles, the pooled fit's quality (fit %, residual) and its session. */
function QualityTable({ row, device }: { row: Identification; device: DeviceRunInfo }) {
  const sessions = runSessionIds(row);
  return (
    <div className="table-wrap">
      <table className="table table-compact" data-testid="device-quality-table">
        <caption className="table-caption">Fit per configuration (pooled fit of all {device.quality.length} records)</caption>
        <thead>
          <tr>
            <th scope="col">Configuration</th>
            <th scope="col">Leg angles</th>
            <th scope="col" className="num">Fit [%]</th>
            <th scope="col" className="num">Residual RMS [mm]</th>
            <th scope="col" className="num">Held-out RMS [mm]</th>
            <th scope="col">Session</th>
          </tr>
        </thead>
        <tbody>
          {device.quality.map((q, i) => {
            const angles = anglesOf(q.configuration);
            const sid = q.session_id ?? sessions[i] ?? null;
            return (
              <tr key={i} data-testid={`device-quality-${i}`}>
                <th scope="row">{q.configuration}</th>
                <td>{angles ? anglesText(angles) : '—'}</td>
                <td className="num" data-testid={`device-quality-fit-${i}`}>{q.fit_percent === null ? '—' : q.fit_percent.toFixed(1)}</td>
                <td className="num">{sig(q.rms_residual_m * 1000, 2)}</td>
                <td className="num">{q.validation_rms_m === null ? '—' : sig(q.validation_rms_m * 1000, 2)}</td>
                <td>
                  {sid ? (
                    <Link to={sessionReviewPath(sid)} data-testid={`device-quality-session-${i}`}>Review</Link>
                  ) : '—'}
                </td>
              </tr>
            );
          })}
        </tbody>
      </table>
    </div>
  );
}

/** What a finished device run adds to the pooled result: the quality per configuration, its sessions, the next suggestion. */
export function DeviceRunDone({ row }: { row: Identification }) {
  const device = row.result?.device;
  if (!device) return null;
  const suggestion = device.suggestion;
  return (
    <div data-testid="device-run-done">
      <QualityTable row={row} device={device} />
      {suggestion?.configuration && (
        <p data-testid="device-run-next">
          For the next visit, the fit suggests <strong>{configurationName(suggestion.configuration)}</strong>
          {suggestion.worst_parameter && (
            <span className="muted"> (it most reduces the largest uncertainty, {suggestion.worst_parameter})</span>
          )}
        </p>
      )}
      <Disclosure storageKey="ident-device-run-details" title="Engineering details" testId="device-run-details">
        <dl className="kv-inline">
          <div><dt>Rig</dt><dd className="mono">{device.device_id}</dd></div>
          <div><dt>Excitation per configuration</dt><dd>{sig(device.duration_s)} s</dd></div>
          <div><dt>Force-loop gain kp</dt><dd>{sig(device.force_gain)}</dd></div>
          <div><dt>Seed</dt><dd>{device.seed}</dd></div>
          <div><dt>Control period</dt><dd>{device.period_s === null ? '—' : `${sig(device.period_s * 1000)} ms`}</dd></div>
        </dl>
        <div className="table-wrap">
          <table className="table table-compact">
            <thead>
              <tr>
                <th scope="col">Configuration</th>
                <th scope="col" className="num">Simulation RMS [mm]</th>
                <th scope="col" className="num">One-step residual RMS [mm]</th>
                <th scope="col" className="num">Samples (1 kHz)</th>
              </tr>
            </thead>
            <tbody>
              {device.quality.map((q, i) => (
                <tr key={i}>
                  <th scope="row">{q.configuration}</th>
                  <td className="num">{sig(q.simulation_rms_m * 1000, 3)}</td>
                  <td className="num">{sig(q.rms_residual_m * 1000, 3)}</td>
                  <td className="num">{q.n_samples}</td>
                </tr>
              ))}
            </tbody>
          </table>
        </div>
      </Disclosure>
    </div>
  );
}

/** A failed device run: the steps as far as they went, and the sessions recorded so far. */
export function DeviceRunFailed({ row }: { row: Identification }) {
  return (
    <div data-testid="device-run-failed">
      <StepList steps={runSteps(row)} testId="device-steps-failed" />
      <RunSessions row={row} title="Sessions recorded before the run ended (their recordings stay)" />
    </div>
  );
}
