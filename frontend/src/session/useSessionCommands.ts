import { useCallback, useState } from 'react';
import { ApiError, api, errorMessage } from '../api/client';
import type { SessionRead } from '../api/types';
import { useActiveSessions } from './ActiveSessions';

type Command = 'stop' | 'estop';

/** Stop / E-STOP for one session, sharing results with the safety bar. */
export function useSessionCommands(sessionId: string, onResult?: (s: SessionRead) => void) {
  const { update, refresh } = useActiveSessions();
  const [pending, setPending] = useState<Command | null>(null);
  const [error, setError] = useState<string | null>(null);

  const run = useCallback(
    async (cmd: Command) => {
      setPending(cmd);
      setError(null);
      try {
        const s = cmd === 'stop' ? await api.stopSession(sessionId) : await api.estopSession(sessionId);
        update(s);
        onResult?.(s);
      } catch (err) {
        const what = cmd === 'estop' ? 'E-STOP' : 'Stop';
        // No answer, or a server fault: the rig may still be moving. A 4xx means the
        // server answered (e.g. the session had already ended).
        const noAnswer = !(err instanceof ApiError) || err.status === 0 || err.status >= 500;
        // Refused (not allowed / not signed in): nothing was stopped either.
        const refused = err instanceof ApiError && (err.status === 401 || err.status === 403);
        const extra = cmd === 'estop' && (noAnswer || refused) ? ' Use the hardware emergency stop now.' : '';
        setError(`${what} request failed: ${errorMessage(err)}.${extra}`);
      } finally {
        setPending(null);
        refresh();
      }
    },
    [sessionId, update, refresh, onResult],
  );

  return {
    stop: useCallback(() => void run('stop'), [run]),
    estop: useCallback(() => void run('estop'), [run]),
    pending,
    error,
  };
}
