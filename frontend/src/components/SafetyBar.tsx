import { Link } from 'react-router-dom';
import type { SessionRead } from '../api/types';
import { useUser } from '../auth/AuthContext';
import { canStopSessions } from '../auth/roles';
import { useActiveSessions } from '../session/ActiveSessions';
import { useSessionCommands } from '../session/useSessionCommands';
import { Button } from './Button';

function SafetyRow({ session }: { session: SessionRead }) {
  const { stop, estop, pending, error } = useSessionCommands(session.id);
  const mayStop = canStopSessions(useUser());
  return (
    <div className="safety-row" data-session-id={session.id}>
      {/* The whole label links to the live page, so truncation never hides the link. */}
      <Link className="safety-label" to={`/session/${encodeURIComponent(session.id)}`} title="Open the live session">
        Session running on <span className="mono">{session.device_id}</span> · {session.mode}
      </Link>
      <div className="safety-actions">
        {mayStop && (
          <Button variant="stop" onClick={stop} disabled={pending === 'stop'} data-testid="safety-stop">
            Stop
          </Button>
        )}
        {/* Never disabled: repeated presses are harmless, a blocked one is not. */}
        <Button variant="estop" onClick={estop} data-testid="safety-estop">
          E-STOP
        </Button>
      </div>
      {error && (
        <div className="safety-error" role="alert">
          {error}
        </div>
      )}
    </div>
  );
}

/** Sticky bar with Stop / E-STOP for every running session, shown on every page. */
export function SafetyBar() {
  const { running } = useActiveSessions();
  if (running.length === 0) return null;
  return (
    <div className="safety-bar" data-testid="safety-bar" role="region" aria-label="Safety controls">
      {running.map((s) => (
        <SafetyRow key={s.id} session={s} />
      ))}
    </div>
  );
}
