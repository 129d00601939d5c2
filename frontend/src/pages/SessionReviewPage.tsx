import { useCallback, useEffect, useMemo, useRef, useState } from 'react';
import { Link, useParams } from 'react-router-dom';
import { ApiError, api, errorMessage } from '../api/client';
import { identifications, type IdentificationSession } from '../api/identification';
import { recordings } from '../api/records';
import type { RecordingEvent, RecordingSeries, RecordingSummary } from '../api/recordTypes';
import { Button } from '../components/Button';
import { Alert, Card } from '../components/Card';
import { EmgReview } from '../components/knee/EmgReview';
import { PatientLink } from '../components/records/PatientLink';
import { ClinicalSummaryCard } from '../components/review/ClinicalSummaryCard';
import { Disclosure } from '../components/Disclosure';
import { EVENT_STYLE, ReviewChart, type ChartColumns } from '../components/ReviewChart';
import { SessionStateBadge } from '../components/StatusBadge';
import { KEY_CHANNELS, isKind } from '../lib/clinicalSummary';
import { fixed, formatDateTime } from '../lib/format';
import { excitationRows, excitationSummary, runText } from '../lib/identificationSession';
import { settingsSummary } from '../lib/kneeFormat';
import { normalizeEvents, normalizeSummary } from '../lib/recording';
import { MAX_SERIES_POINTS } from '../lib/query';
import {
  around,
  channelColumns,
  clampWindow,
  fullWindow,
  pan,
  sameWindow,
  zoomOut,
  type TimeWindow,
} from '../lib/reviewWindow';
import { channelLabel, displayUnit, formatDisplay, sortChannels } from '../lib/units';
import { useLoad } from '../lib/useLoad';

const UNIT_COLOR: Record<string, string> = {
  mm: '#0b4fc4',
  '°': '#0b4fc4',
  'mm/s': '#6b3fd4',
  '°/s': '#6b3fd4',
  N: '#12733a',
  'N·m': '#12733a',
  bar: '#b35c00',
};
const OTHER_COLOR = '#3b4657';
/** Refetch this long after the last zoom / pan, so a burst of clicks costs one request. */
const REFETCH_DELAY_MS = 150;

function SummaryCard({ summary }: { summary: RecordingSummary }) {
  const events = Object.entries(summary.events ?? {});
  return (
    <Card title="Recording">
      <dl className="kv" data-testid="review-summary">
        <dt>Duration [s]</dt>
        <dd data-testid="summary-duration">{fixed(summary.duration_s, 1)}</dd>
        <dt>Frames</dt>
        <dd data-testid="summary-frames">{summary.frames}</dd>
        <dt>Lost frames</dt>
        <dd data-testid="summary-lost-frames">{summary.lost_frames}</dd>
        <dt>Tracking error RMS [mm]</dt>
        <dd data-testid="summary-tracking-error">{fixed(summary.tracking_error_rms_mm, 2)}</dd>
        <dt>Peak force [N]</dt>
        <dd data-testid="summary-peak-force">{fixed(summary.peak_force_N, 1)}</dd>
        <dt>Events</dt>
        <dd data-testid="summary-events">
          {events.length === 0 ? 'none' : events.map(([k, n]) => `${k} ${n}`).join(' · ')}
        </dd>
      </dl>
    </Card>
  );
}

function ChannelStatsCard({ summary, channels }: { summary: RecordingSummary; channels: string[] }) {
  return (
    <Card title="Channel statistics">
      <div className="table-wrap">
        <table className="table table-compact" data-testid="review-channel-stats">
          <thead>
            <tr>
              <th scope="col">Channel</th>
              <th scope="col">Unit</th>
              <th scope="col" className="num">
                min
              </th>
              <th scope="col" className="num">
                max
              </th>
              <th scope="col" className="num">
                mean
              </th>
              <th scope="col" className="num">
                RMS
              </th>
            </tr>
          </thead>
          <tbody>
            {channels.map((name) => {
              const c = summary.channels[name];
              if (!c) return null;
              const du = displayUnit(c.unit);
              return (
                <tr key={name}>
                  <th scope="row">
                    {channelLabel(name)} <span className="mono muted">{name}</span>
                  </th>
                  <td>{du.unit}</td>
                  <td className="num">{formatDisplay(c.min, du)}</td>
                  <td className="num">{formatDisplay(c.max, du)}</td>
                  <td className="num">{formatDisplay(c.mean, du)}</td>
                  <td className="num">{formatDisplay(c.rms, du)}</td>
                </tr>
              );
            })}
          </tbody>
        </table>
      </div>
    </Card>
  );
}

function EventsCard({ events, onPick }: { events: RecordingEvent[]; onPick: (e: RecordingEvent) => void }) {
  return (
    <Card title="Events">
      {events.length === 0 ? (
        <p className="muted" data-testid="review-events">
          No events recorded.
        </p>
      ) : (
        <div className="table-wrap events-wrap">
          <table className="table table-compact" data-testid="review-events">
            <thead>
              <tr>
                <th scope="col" className="num">
                  t [s]
                </th>
                <th scope="col">Kind</th>
                <th scope="col">Detail</th>
              </tr>
            </thead>
            <tbody>
              {events.map((e, i) => (
                <tr key={i}>
                  <td className="num">
                    <button type="button" className="linklike" onClick={() => onPick(e)} title="Zoom to this event">
                      {fixed(e.t_s, 3)}
                    </button>
                  </td>
                  <td>
                    <span className="event-key" style={{ borderColor: (EVENT_STYLE[e.kind] ?? { color: '#8a4b00' }).color }} />
                    {e.kind}
                  </td>
                  <td>{e.detail}</td>
                </tr>
              ))}
            </tbody>
          </table>
        </div>
      )}
    </Card>
  );
}

/** An identification session (seed 003 on the rig): the configuration, the force gain and the excitation it ran with. */
function IdentificationCard({ data, patientId }: { data: IdentificationSession; patientId: number | undefined }) {
  const run = runText(data.run);
  return (
    <Card title="Identification excitation">
      <dl className="kv" data-testid="review-identification" data-source={data.source}>
        {excitationRows(data).map((r) => (
          <div key={r.key} className="kv-row">
            <dt>{r.label}</dt>
            <dd data-testid={`review-identification-${r.key}`}>{r.value}</dd>
          </div>
        ))}
        {run && data.run && (
          <div className="kv-row">
            <dt>Run</dt>
            <dd data-testid="review-identification-run">
              {patientId !== undefined ? (
                <Link to={`/patients/${encodeURIComponent(patientId)}/identification?id=${data.run.identification_id}`}>{run}</Link>
              ) : run}
            </dd>
          </div>
        )}
      </dl>
      {data.source !== 'recording' && (
        <p className="muted">The recording is gone: only what the session row and its run kept is shown.</p>
      )}
    </Card>
  );
}

export function SessionReviewPage() {
  const { id = '' } = useParams();
  const session = useLoad((signal) => api.getSession(id, signal), [id]);
  const summary = useLoad(async (signal) => normalizeSummary(await recordings.summary(id, signal)), [id]);
  const events = useLoad(async (signal) => normalizeEvents(await recordings.events(id, signal)), [id]);
  const clinical = useLoad((signal) => recordings.clinicalSummary(id, signal), [id]);
  // An identification session has no admittance gains: what it ran with is the excitation's.
  // (SessionMode lists the modes a client may start; the wire has the backend's own too.)
  const identifying = (session.data?.mode as string | undefined) === 'identification';
  const excitation = useLoad(
    async (signal) => (identifying ? identifications.session(id, signal) : null),
    [id, identifying],
  );

  const duration = summary.data?.duration_s ?? session.data?.recording?.duration_s ?? null;
  const channels = useMemo(() => {
    const s = summary.data;
    if (!s) return [];
    const units = Object.fromEntries(Object.entries(s.channels).map(([k, v]) => [k, v.unit]));
    return sortChannels(Object.keys(s.channels), units);
  }, [summary.data]);

  // A clinician's channels first; the controller's internals behind "Engineering details".
  const kind = session.data?.device_kind ?? 'pneumatic';
  const keyChannels = useMemo(
    () => (isKind(kind) ? channels.filter((c) => KEY_CHANNELS[kind].includes(c)) : channels.slice(0, 2)),
    [channels, kind],
  );
  const otherChannels = useMemo(() => channels.filter((c) => !keyChannels.includes(c)), [channels, keyChannels]);

  const [view, setView] = useState<TimeWindow | null>(null);
  const [series, setSeries] = useState<RecordingSeries | null>(null);
  const [seriesError, setSeriesError] = useState<string | null>(null);
  const [fetching, setFetching] = useState(false);
  const chartsRef = useRef<HTMLDivElement>(null);

  // Start on the whole recording once its length is known.
  useEffect(() => {
    if (duration !== null && view === null) setView(fullWindow(duration));
  }, [duration, view]);

  // Fetch the series for the visible window (debounced; the previous request is aborted).
  const channelKey = channels.join(',');
  useEffect(() => {
    if (!view || channels.length === 0) return;
    const ctrl = new AbortController();
    const timer = setTimeout(() => {
      const width = chartsRef.current?.clientWidth ?? 1200;
      setFetching(true);
      recordings
        .series(id, channels, view, Math.min(MAX_SERIES_POINTS, Math.max(200, Math.round(width))), duration, ctrl.signal)
        .then((s) => {
          setSeries(s);
          setSeriesError(null);
        })
        .catch((err: unknown) => {
          if (!ctrl.signal.aborted) setSeriesError(errorMessage(err));
        })
        .finally(() => {
          if (!ctrl.signal.aborted) setFetching(false);
        });
    }, REFETCH_DELAY_MS);
    return () => {
      clearTimeout(timer);
      ctrl.abort();
    };
    // channelKey stands for channels.
  }, [id, view?.t0, view?.t1, channelKey, duration]);

  const zoomTo = useCallback(
    (w: TimeWindow) => {
      if (duration === null) return;
      const next = clampWindow(w, duration);
      setView((v) => (v && sameWindow(v, next) ? v : next));
    },
    [duration],
  );
  const reset = useCallback(() => {
    if (duration !== null) zoomTo(fullWindow(duration));
  }, [duration, zoomTo]);

  const columns = useMemo(() => {
    const out: Record<string, ChartColumns> = {};
    for (const name of channels) {
      const du = displayUnit(summary.data?.channels[name]?.unit ?? series?.channels[name]?.unit ?? '');
      out[name] = series ? channelColumns(series, name, du) : [[], [], [], []];
    }
    return out;
  }, [series, channels, summary.data]);

  const s = session.data;
  const notFound = session.cause instanceof ApiError && session.cause.status === 404;
  const noRecording =
    (s?.recording && !s.recording.available) ||
    (summary.cause instanceof ApiError && (summary.cause.status === 404 || summary.cause.status === 409));
  const eventList = events.data ?? [];

  const chart = (name: string) => {
    const du = displayUnit(summary.data?.channels[name]?.unit ?? '');
    return (
      <ReviewChart
        key={name}
        channel={name}
        label={channelLabel(name)}
        unit={du.unit}
        color={UNIT_COLOR[du.unit] ?? OTHER_COLOR}
        data={columns[name] ?? [[], [], [], []]}
        view={view ?? { t0: 0, t1: 1 }}
        events={eventList}
        onZoom={zoomTo}
        onReset={reset}
      />
    );
  };
  const zoomed = view !== null && duration !== null && !sameWindow(view, fullWindow(duration));

  return (
    <>
      <Card className="session-head">
        <div className="page-header">
          <h1>Session review</h1>
          {s && <SessionStateBadge state={s.state} testId="review-state" />}
          <span className="spacer" />
          <a
            className="btn btn-primary"
            href={noRecording ? undefined : recordings.reportUrl(id)}
            download
            aria-disabled={noRecording ? true : undefined}
            data-testid="btn-export-pdf"
            title="The session's report for the patient's file, with a signature line"
          >
            Report (PDF)
          </a>
          <a
            className="btn"
            href={noRecording ? undefined : recordings.csvUrl(id)}
            download
            aria-disabled={noRecording ? true : undefined}
            data-testid="btn-export-csv"
          >
            Export CSV
          </a>
          <a
            className="btn"
            href={noRecording ? undefined : recordings.mcapUrl(id)}
            download
            aria-disabled={noRecording ? true : undefined}
            data-testid="btn-export-mcap"
          >
            Export MCAP
          </a>
        </div>
        {s && (
          <dl className="kv-inline" data-testid="review-info">
            {s.patient_id !== undefined && (
              <div>
                <dt>Patient</dt>
                <dd>
                  <PatientLink id={s.patient_id} testId="review-patient" />
                </dd>
              </div>
            )}
            <div>
              <dt>Device</dt>
              <dd className="mono">{s.device_id}</dd>
            </div>
            <div>
              <dt>Mode</dt>
              <dd>{s.mode}</dd>
            </div>
            {identifying ? (
              <div>
                <dt>Excitation</dt>
                <dd data-testid="review-gains">
                  {excitation.data ? excitationSummary(excitation.data) : excitation.error ? '—' : 'loading…'}
                </dd>
              </div>
            ) : (
              <div>
                <dt>{(s.device_kind ?? 'pneumatic') === 'pneumatic' ? 'Gains' : 'Settings'}</dt>
                <dd className="num" data-testid="review-gains">{settingsSummary(s)}</dd>
              </div>
            )}
            <div>
              <dt>Started</dt>
              <dd>{formatDateTime(s.started_at)}</dd>
            </div>
            <div>
              <dt>Ended</dt>
              <dd>
                {s.stopped_at ? formatDateTime(s.stopped_at) : '—'}
                {s.stop_reason ? ` (${s.stop_reason})` : ''}
              </dd>
            </div>
            {s.state === 'running' && (
              <div>
                <dt>Live</dt>
                <dd>
                  <Link to={`/session/${encodeURIComponent(s.id)}`}>Open the live view</Link>
                </dd>
              </div>
            )}
          </dl>
        )}
      </Card>

      {excitation.data && <IdentificationCard data={excitation.data} patientId={s?.patient_id} />}
      {excitation.error && (
        <Alert tone="warning" title="Could not load what the identification session ran with" testId="review-identification-error">
          {excitation.error}
        </Alert>
      )}
      {session.error && (
        <Alert tone="danger" title={notFound ? 'Session not found' : 'Could not load the session'} testId="review-error">
          {notFound ? 'There is no such session, or its patient is not shared with you.' : session.error}
        </Alert>
      )}
      {noRecording && !notFound && (
        <Alert tone="info" title="No recording" testId="review-no-recording">
          This session has no recording to review.
        </Alert>
      )}
      {summary.error && !noRecording && !notFound && (
        <Alert tone="danger" title="Could not load the recording summary">
          {summary.error}
        </Alert>
      )}
      {summary.data?.truncated && (
        <Alert tone="warning" title="The recording is incomplete" testId="review-truncated">
          {summary.data.truncation_reason ?? 'The recorder did not close the file.'} What was saved up to then is shown.
        </Alert>
      )}
      {seriesError && (
        <Alert tone="danger" title="Could not load the chart data" testId="review-series-error">
          {seriesError}
        </Alert>
      )}

      {summary.data && !noRecording && (
        <>
          <div className="grid-2 grid-2-even">
            {clinical.data ? (
              <ClinicalSummaryCard summary={clinical.data} />
            ) : clinical.error ? (
              <Alert tone="danger" title="Could not compute the session summary" testId="clinical-summary-error">
                {clinical.error}
              </Alert>
            ) : (
              <p className="muted">Computing the session summary…</p>
            )}
            {events.error ? (
              <Alert tone="danger" title="Could not load the events">
                {events.error}
              </Alert>
            ) : (
              <EventsCard
                events={eventList}
                onPick={(e) => duration !== null && zoomTo(around(e.t_s, Math.min(4, duration), duration))}
              />
            )}
          </div>
          {/* The knee exoskeleton's evidence first: muscle activity with and without help. */}
          {s?.device_kind === 'knee_exo' && <EmgReview session={s} />}
          <Card
            title={
              <>
                Movement and effort{' '}
                <span className="muted" data-testid="review-window">
                  {view ? `${fixed(view.t0, 2)}–${fixed(view.t1, 2)} s` : ''}
                  {duration !== null ? ` of ${fixed(duration, 2)} s` : ''}
                </span>{' '}
                {fetching && <span className="muted">· loading…</span>}
              </>
            }
          >
            <div className="review-toolbar">
              <Button small onClick={() => view && duration !== null && zoomTo(pan(view, -0.5, duration))} disabled={!zoomed}>
                ◀ Earlier
              </Button>
              <Button small onClick={() => view && duration !== null && zoomTo(pan(view, 0.5, duration))} disabled={!zoomed}>
                Later ▶
              </Button>
              <Button
                small
                onClick={() => view && duration !== null && zoomTo(zoomOut(view, duration))}
                disabled={!zoomed}
                data-testid="review-zoom-out"
              >
                Zoom out
              </Button>
              <Button small onClick={reset} disabled={!zoomed} data-testid="review-zoom-reset">
                Show all
              </Button>
              <span className="muted chart-note">Drag across a chart to zoom in; double-click to show all.</span>
            </div>
            <div ref={chartsRef} className="review-charts" data-testid="review-key-charts">
              {view && keyChannels.map(chart)}
            </div>
          </Card>
          <Disclosure
            storageKey="review-engineering"
            title="Engineering details: every recorded channel, frame counts and channel statistics"
            testId="review-engineering"
          >
            <SummaryCard summary={summary.data} />
            <Card title="Other recorded channels">
              <div className="review-charts">{view && otherChannels.map(chart)}</div>
            </Card>
            <ChannelStatsCard summary={summary.data} channels={channels} />
          </Disclosure>
        </>
      )}
      {!summary.data && !summary.error && <p className="muted">Loading the recording…</p>}
    </>
  );
}
