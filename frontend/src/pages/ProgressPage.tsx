import { useMemo } from 'react';
import { Link, useParams } from 'react-router-dom';
import { ApiError } from '../api/client';
import { identifications, type Identification, type ParameterName } from '../api/identification';
import { patients } from '../api/records';
import { Alert, Card } from '../components/Card';
import { EmgProgressChart } from '../components/review/EmgProgressChart';
import { ProgressChart } from '../components/review/ProgressChart';
import {
  HEADLINE_METRICS,
  KIND_LABEL,
  PROGRESS_METRICS,
  formatMetric,
  metricFor,
  metricSeries,
  progressByKind,
  type DeviceKind,
  type ProgressRow,
} from '../lib/clinicalSummary';
import { formatDateTime } from '../lib/format';
import { useLoad } from '../lib/useLoad';

const LEG_JOINTS = [
  ['1', 'hip'],
  ['2', 'knee'],
  ['3', 'ankle'],
] as const;

/** The identified joint stiffness and damping over the identifications (seed 003's K and C). */
function IdentifiedLegCard({ items }: { items: Identification[] }) {
  const { done, xs, kLines, cLines } = useMemo(() => {
    const finished = items
      .filter((i) => i.status === 'done' && i.result)
      .sort((a, b) => Date.parse(a.created_at) - Date.parse(b.created_at));
    const lines = (p: 'K' | 'C') =>
      LEG_JOINTS.map(([n, joint]) => ({
        label: `${p}${n} ${joint}`,
        values: finished.map((i) => i.result?.parameters[`${p}${n}` as ParameterName]?.value ?? null),
      }));
    return {
      done: finished,
      xs: finished.map((i) => Date.parse(i.created_at) / 1000),
      kLines: lines('K'),
      cLines: lines('C'),
    };
  }, [items]);
  return (
    <Card title="Identified leg (stiffness and damping per joint)">
      {done.length === 0 ? (
        <p className="muted" data-testid="progress-leg-none">
          No finished identification yet.
        </p>
      ) : (
        <div className="progress-charts">
          <ProgressChart title="Joint stiffness K" unit="N·m/rad" xs={xs} lines={kLines} testId="progress-chart-K" />
          <ProgressChart title="Joint damping C" unit="N·m·s/rad" xs={xs} lines={cLines} testId="progress-chart-C" />
        </div>
      )}
    </Card>
  );
}

function KindSection({ kind, rows, patientId }: { kind: DeviceKind; rows: ProgressRow[]; patientId: number }) {
  // Memoised: a chart is rebuilt only when its data change.
  const charts = useMemo(
    () =>
      PROGRESS_METRICS[kind].map((key) => {
        const metric = metricFor(kind, key);
        const [xs, ys] = metricSeries(rows, key);
        return { key, metric, xs, lines: [{ label: metric.label, values: ys }] };
      }),
    [kind, rows],
  );
  const columns = HEADLINE_METRICS[kind].filter((m) => m.key !== 'duration_s');
  return (
    <Card
      title={
        <>
          {KIND_LABEL[kind]} <span className="muted">({rows.length} session{rows.length === 1 ? '' : 's'})</span>
        </>
      }
    >
      <div data-testid={`progress-${kind}`} data-sessions={rows.length}>
        <div className="progress-charts">
          {charts.map((c) => (
            <ProgressChart
              key={c.key}
              title={c.metric.label}
              unit={c.metric.unit}
              xs={c.xs}
              lines={c.lines}
              testId={`progress-chart-${kind}-${c.key}`}
            />
          ))}
          {kind === 'knee_exo' && <EmgProgressChart rows={rows} patientId={patientId} />}
        </div>
        <div className="table-wrap">
          <table className="table table-compact" data-testid={`progress-table-${kind}`}>
            <thead>
              <tr>
                <th scope="col">Date</th>
                <th scope="col">Device</th>
                <th scope="col">Mode</th>
                <th scope="col">Ended</th>
                {columns.map((m) => (
                  <th key={m.key} scope="col" className="num">
                    {m.label} [{m.unit}]
                  </th>
                ))}
              </tr>
            </thead>
            <tbody>
              {rows.map((r) => (
                <tr key={r.session_id} data-testid="progress-row" data-session-id={r.session_id}>
                  <td>
                    <Link to={`/sessions/${encodeURIComponent(r.session_id)}/review`}>{formatDateTime(r.started_at)}</Link>
                  </td>
                  <td className="mono">{r.device_id}</td>
                  <td>{r.mode}</td>
                  <td>{r.state}</td>
                  {r.metrics === null ? (
                    <td colSpan={columns.length} className="muted">
                      {r.summary_error ?? 'no summary'}
                    </td>
                  ) : (
                    columns.map((m) => (
                      <td key={m.key} className="num">
                        {formatMetric(r.metrics?.[m.key], m)}
                      </td>
                    ))
                  )}
                </tr>
              ))}
            </tbody>
          </table>
        </div>
      </div>
    </Card>
  );
}

/** A patient's sessions over the visits, per device kind, and the identified leg. */
export function ProgressPage() {
  const { id = '' } = useParams();
  const pid = Number(id);
  const patient = useLoad((signal) => patients.get(pid, signal), [pid]);
  const progress = useLoad((signal) => patients.progress(pid, signal), [pid]);
  const idents = useLoad((signal) => identifications.list(pid, signal), [pid]);
  const groups = useMemo(() => progressByKind(progress.data ?? []), [progress.data]);
  const notFound = patient.cause instanceof ApiError && patient.cause.status === 404;
  const kinds = Object.keys(groups) as DeviceKind[];
  return (
    <>
      <div className="page-header">
        <h1>Progress</h1>
        {patient.data && (
          <span className="muted patient-sub">
            <Link to={`/patients/${pid}`} data-testid="progress-patient">
              {patient.data.name}
            </Link>
          </span>
        )}
      </div>
      {notFound && (
        <Alert tone="danger" title="Patient not found" testId="progress-error">
          There is no such patient, or they are not shared with you.
        </Alert>
      )}
      {progress.error && !notFound && (
        <Alert tone="danger" title="Could not load the sessions" testId="progress-error">
          {progress.error}
        </Alert>
      )}
      {progress.loading && !progress.data && <p className="muted">Loading the sessions…</p>}
      {progress.data && kinds.length === 0 && (
        <p className="muted" data-testid="progress-empty">
          No ended session yet.
        </p>
      )}
      <div className="progress-sections">
        {kinds.map((k) => (
          <KindSection key={k} kind={k} rows={groups[k] ?? []} patientId={pid} />
        ))}
        {idents.data && <IdentifiedLegCard items={idents.data} />}
      </div>
    </>
  );
}
