import { useCallback, useEffect, useMemo, useRef, useState } from 'react';
import { Link, useParams } from 'react-router-dom';
import { api, errorMessage } from '../api/client';
import { openSessionStream, type StreamStatus } from '../api/stream';
import { REJECT_REASONS, type Gains, type SessionRead } from '../api/types';
import { Button } from '../components/Button';
import { Alert, Card } from '../components/Card';
import { GroupChart } from '../components/GroupChart';
import { AssistCard } from '../components/knee/AssistCard';
import { LiveAssistCard } from '../components/knee/LiveAssistCard';
import { EmgLiveCharts } from '../components/knee/EmgLiveCharts';
import { LiveChart } from '../components/LiveChart';
import { PatientLink } from '../components/records/PatientLink';
import { LiveGainsCard } from '../components/stability/LiveGainsCard';
import { Leg3DView } from '../components/cable/Leg3DView';
import { CalibrationNote } from '../components/calibration/CalibrationNote';
import { SessionStateBadge, StatusBadge, type Tone } from '../components/StatusBadge';
import { RollingChannelBuffer } from '../lib/channelBuffer';
import { chartsFor } from '../lib/channels';
import { LiveEmg } from '../lib/emgLive';
import { parseInstant } from '../lib/format';
import { settingsSummary } from '../lib/kneeFormat';
import { useUser } from '../auth/AuthContext';
import { canStopSessions } from '../auth/roles';
import { useActiveSessions } from '../session/ActiveSessions';
import { useSessionCommands } from '../session/useSessionCommands';

const WINDOW_S = 10;

function formatTime(iso: string | null): string {
  if (!iso) return '—';
  const d = parseInstant(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleTimeString();
}

function formatMs(seconds: number | null | undefined): string {
  return seconds === null || seconds === undefined || !Number.isFinite(seconds) ? '—' : (seconds * 1000).toFixed(2);
}

/** A device flag shown as a yes/no badge; `badTone` is used when the flag is set. */
function Flag({ on, badTone, testId }: { on: boolean | undefined; badTone: Tone; testId: string }) {
  if (on === undefined) return <span data-testid={testId}>—</span>;
  return <StatusBadge tone={on ? badTone : 'ok'} label={on ? 'yes' : 'no'} testId={testId} />;
}

function SessionHeader({ session }: { session: SessionRead }) {
  const t = session.trajectory;
  const pneumatic = (session.device_kind ?? 'pneumatic') === 'pneumatic';
  return (
    <dl className="kv-inline" data-testid="session-info">
      {session.patient_id !== undefined && (
        <div>
          <dt>Patient</dt>
          <dd>
            <PatientLink id={session.patient_id} testId="session-patient-link" />
          </dd>
        </div>
      )}
      <div>
        <dt>Device</dt>
        <dd className="mono" data-testid="session-device">
          {session.device_id}
        </dd>
      </div>
      <div>
        <dt>Mode</dt>
        <dd data-testid="session-mode">{session.mode}</dd>
      </div>
      <div>
        <dt>{pneumatic ? 'Gains' : 'Settings'}</dt>
        <dd className="num" data-testid="session-gains">
          {settingsSummary(session)}
        </dd>
      </div>
      {pneumatic && (
        <div>
          <dt>Trajectory</dt>
          <dd className="num">
            {t.kind} · {t.amplitude_m} m{t.kind === 'sine' && t.frequency_hz != null ? ` · ${t.frequency_hz} Hz` : ''}
          </dd>
        </div>
      )}
      <div>
        <dt>Started</dt>
        <dd>{formatTime(session.started_at)}</dd>
      </div>
      {session.stopped_at && (
        <div>
          <dt>Ended</dt>
          <dd>
            {formatTime(session.stopped_at)}
            {session.stop_reason ? ` (${session.stop_reason})` : ''}
          </dd>
        </div>
      )}
    </dl>
  );
}

function Counters({ session }: { session: SessionRead | null }) {
  const s = session?.stats;
  const f = session?.device_flags;
  const rejectedTotal = s ? REJECT_REASONS.reduce((sum, r) => sum + (s.rejected[r] ?? 0), 0) : undefined;
  return (
    <Card title="Counters">
      <dl className="kv" data-testid="counters">
        <dt>Frames</dt>
        <dd data-testid="counter-frames">{s?.frames ?? '—'}</dd>
        <dt>Rejected frames</dt>
        <dd data-testid="counter-rejected">{rejectedTotal ?? '—'}</dd>
        {REJECT_REASONS.map((r) => (
          <RejectRow key={r} reason={r} count={s?.rejected[r]} />
        ))}
        <dt>Missed deadlines</dt>
        <dd data-testid="counter-missed">{s?.missed_deadlines ?? '—'}</dd>
        <dt className="sub">· late commands</dt>
        <dd className="sub" data-testid="counter-late">
          {s?.late_commands ?? '—'}
        </dd>
        <dt>Loop period error p99 [ms]</dt>
        <dd data-testid="counter-p99">{formatMs(s?.period_error_p99_s)}</dd>
      </dl>
      <h3 style={{ marginTop: 'var(--space-5)' }}>Device flags</h3>
      <dl className="kv">
        <dt>Safe state</dt>
        <dd>
          <Flag on={f?.safe_state} badTone="warning" testId="flag-safe-state" />
        </dd>
        <dt>E-stop latched</dt>
        <dd>
          <Flag on={f?.estop_latched} badTone="danger" testId="flag-estop-latched" />
        </dd>
        <dt>Watchdog tripped</dt>
        <dd>
          <Flag on={f?.watchdog_tripped} badTone="danger" testId="flag-watchdog" />
        </dd>
      </dl>
    </Card>
  );
}

function RejectRow({ reason, count }: { reason: string; count: number | undefined }) {
  return (
    <>
      <dt className="sub">· {reason}</dt>
      <dd className="sub" data-testid={`counter-rejected-${reason}`}>
        {count ?? '—'}
      </dd>
    </>
  );
}

const STREAM_LABEL: Record<StreamStatus, { tone: Tone; label: string }> = {
  connecting: { tone: 'warning', label: 'connecting' },
  open: { tone: 'ok', label: 'live' },
  closed: { tone: 'neutral', label: 'closed' },
};

export function LiveSessionPage() {
  const { id = '' } = useParams();
  const user = useUser();
  // Viewers watch; Stop is not theirs (the server answers 403). E-STOP is for everyone.
  const mayStop = canStopSessions(user);
  const { update } = useActiveSessions();
  const [session, setSession] = useState<SessionRead | null>(null);
  const [loadError, setLoadError] = useState<string | null>(null);
  // The stream closed and the server did not answer: the therapist must know at once.
  const [serverLost, setServerLost] = useState(false);
  const [stream, setStream] = useState<{ status: StreamStatus; detail?: string }>({ status: 'connecting' });
  const [connectNonce, setConnectNonce] = useState(0);
  // A fresh buffer per session; samples go straight in without re-rendering the page. Channels by
  // name: the pneumatic chart reads its four, other kinds get charts from the kind and what the stream sends.
  const channelBuffer = useMemo(() => new RollingChannelBuffer(WINDOW_S), [id]);
  const [channels, setChannels] = useState<string[]>([]);
  const emg = useMemo(() => new LiveEmg(WINDOW_S), [id]);
  const [emgChannels, setEmgChannels] = useState<string[]>([]);
  // Set once the session is known to have ended: later telemetry is ignored, freezing the chart.
  const endedRef = useRef(false);

  const acceptSession = useCallback(
    (s: SessionRead) => {
      if (s.state !== 'running') endedRef.current = true;
      setSession(s);
      update(s);
    },
    [update],
  );
  const commands = useSessionCommands(id, acceptSession);

  useEffect(() => {
    endedRef.current = false;
    setSession(null);
    setLoadError(null);
  }, [id]);

  useEffect(() => {
    const ctrl = new AbortController();
    setServerLost(false);
    const fetchSession = (afterClose = false) =>
      api
        .getSession(id, ctrl.signal)
        .then((next) => {
          setServerLost(false);
          acceptSession(next);
        })
        .catch((err: unknown) => {
          if (ctrl.signal.aborted) return;
          setLoadError(errorMessage(err));
          // The stream closed and the server does not answer either: the alarm.
          if (afterClose) setServerLost(true);
        });
    void fetchSession();
    const conn = openSessionStream(id, {
      onTelemetry: (samples) => {
        if (endedRef.current) return;
        const known = channelBuffer.channels.length;
        channelBuffer.push(samples);
        if (channelBuffer.channels.length !== known) setChannels(channelBuffer.channels);
      },
      onEmg: (msg) => {
        if (endedRef.current) return;
        const known = emg.channels.join(',');
        emg.push(msg);
        if (emg.channels.join(',') !== known) setEmgChannels(emg.channels);
      },
      onSession: acceptSession,
      onStatus: (status, detail) => {
        setStream({ status, detail });
        // The final `session` message may have been missed; ask once for the truth.
        if (status === 'closed') void fetchSession(true);
      },
    });
    return () => {
      ctrl.abort();
      conn.close();
    };
  }, [id, channelBuffer, emg, acceptSession, connectNonce]);

  // Until the session is loaded its kind is unknown: the pneumatic chart, as before kinds existed.
  const kind = session ? (session.device_kind ?? 'pneumatic') : null;
  const generic = kind !== null && kind !== 'pneumatic';
  const charts = useMemo(() => (generic && kind ? chartsFor(kind, channels) : []), [generic, kind, channels]);

  const running = session?.state === 'running';
  const frozen = (session !== null && !running) || stream.status === 'closed';
  const streamBadge = STREAM_LABEL[stream.status];

  return (
    <>
      <Card className="session-head">
        <div className="page-header">
          <h1>Session</h1>
          {session && serverLost ? (
            // Its last known state is no longer known to hold.
            <span className="badge badge-danger badge-large" data-testid="session-state">
              unknown (server lost)
            </span>
          ) : session ? (
            <SessionStateBadge state={session.state} large testId="session-state" />
          ) : (
            <span className="badge badge-neutral badge-large" data-testid="session-state">
              {loadError ? 'unknown' : 'loading'}
            </span>
          )}
          {!mayStop && (
            <span className="badge badge-neutral" data-testid="viewer-badge">
              watching (read-only)
            </span>
          )}
          <span className="spacer" />
          {mayStop && (
            <Button
              variant="stop"
              onClick={commands.stop}
              disabled={!running || commands.pending === 'stop'}
              data-testid="btn-stop"
            >
              Stop
            </Button>
          )}
          {/* Never disabled: the client's idea of the state may be stale. */}
          <Button variant="estop" onClick={commands.estop} data-testid="btn-estop">
            E-STOP
          </Button>
        </div>
        {session && <SessionHeader session={session} />}
      </Card>

      {serverLost && running && (
        <Alert tone="danger" title="Lost the console server" testId="alarm-server-lost">
          The live stream closed and the server does not answer. The device stops on its own when its commands
          stop (within 0.1 s); this page cannot confirm the session&apos;s state until the server answers again.{' '}
          <Button small onClick={() => setConnectNonce((n) => n + 1)} data-testid="btn-reconnect-lost">
            Reconnect
          </Button>
        </Alert>
      )}
      {commands.error && (
        <Alert tone="danger" title="Command failed" testId="command-error">
          {commands.error}
        </Alert>
      )}
      {loadError && !session && (
        <Alert tone="danger" title="Could not load the session" testId="session-error">
          {loadError} <Link to="/">Back to devices</Link>
        </Alert>
      )}
      {session && session.state !== 'running' && (
        <Alert
          tone={session.state === 'stopped' ? 'info' : 'danger'}
          title={`Session ${session.state}`}
          testId="session-ended"
        >
          {session.stop_reason ? `Reason: ${session.stop_reason}. ` : ''}
          {channelBuffer.total > 0
            ? 'The chart shows the last data received.'
            : 'No live data was received on this page before the session ended.'}{' '}
          {session.recording?.available !== false && (
            <Link to={`/sessions/${encodeURIComponent(session.id)}/review`} data-testid="link-review">
              Review the recording
            </Link>
          )}
        </Alert>
      )}

      {/* Nothing to chart for a session that could not be loaded at all. */}
      {(session !== null || loadError === null) && (
        <div className="grid-2">
          <Card
            title={
              <>
                Live telemetry <span className="muted">(last {WINDOW_S} s)</span>{' '}
                <StatusBadge tone={streamBadge.tone} label={`stream ${streamBadge.label}`} testId="stream-status" />
              </>
            }
          >
            {generic ? (
              <div className="group-charts" data-testid="live-charts" data-kind={kind}>
                {charts.length === 0 && <p className="muted">Waiting for telemetry…</p>}
                {charts.map((spec) => (
                  <GroupChart key={spec.id} spec={spec} source={channelBuffer} frozen={frozen} />
                ))}
              </div>
            ) : (
              <LiveChart buffer={channelBuffer} frozen={frozen} />
            )}
            {stream.status === 'closed' && running && !serverLost && (
              <Alert tone="warning" title="Live stream closed while the session is running">
                {stream.detail ? `${stream.detail}. ` : ''}
                <Button small onClick={() => setConnectNonce((n) => n + 1)} data-testid="btn-reconnect">
                  Reconnect
                </Button>
              </Alert>
            )}
          </Card>
          <Counters session={session} />
        </div>
      )}
      {kind === 'knee_exo' && session && <AssistCard session={session} buffer={channelBuffer} />}
      {kind === 'knee_exo' && session?.mode === 'active-assisted' && (
        <LiveAssistCard key={session.id} session={session} canChange={running && mayStop} onApplied={acceptSession} />
      )}
      {kind === 'knee_exo' && (
        <Card title={<>EMG <span className="muted">(last {WINDOW_S} s)</span></>}>
          <EmgLiveCharts emg={emg} channels={emgChannels} frozen={frozen} />
        </Card>
      )}
      {kind === 'cable' && session && <CalibrationNote session={session} />}
      {kind === 'cable' && session && <Leg3DView sessionId={session.id} />}
      {session && running && mayStop && kind === 'pneumatic' && session.gains && (
        <LiveGainsCard key={session.id} session={session as SessionRead & { gains: Gains }} onApplied={acceptSession} />
      )}
    </>
  );
}
