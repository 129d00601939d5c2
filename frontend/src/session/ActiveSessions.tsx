import { createContext, useCallback, useContext, useMemo, useState, type ReactNode } from 'react';
import { api } from '../api/client';
import type { SessionRead } from '../api/types';
import { usePolling } from '../lib/usePolling';
import { mergeRunning } from './mergeSessions';

interface ActiveSessionsValue {
  /** Sessions currently in state `running`, as last known. */
  running: SessionRead[];
  /** Error from the last poll, if the backend could not be reached. */
  error: string | null;
  refresh: () => void;
  /** Feed a fresher copy of a session (e.g. from a stream or a stop call) without waiting for a poll. */
  update: (session: SessionRead) => void;
}

const Ctx = createContext<ActiveSessionsValue | null>(null);

// Fast enough that the safety bar appears promptly when a session starts elsewhere.
const POLL_MS = 2000;

export function ActiveSessionsProvider({ children }: { children: ReactNode }) {
  const poll = usePolling((signal) => api.listSessions(signal, true), POLL_MS);
  // Copies reported by pages (stream messages, create/stop answers), newer than a poll may be.
  const [reported, setReported] = useState<Record<string, SessionRead>>({});

  const update = useCallback((s: SessionRead) => {
    setReported((r) => ({ ...r, [s.id]: s }));
  }, []);

  const running = useMemo(() => mergeRunning(poll.data ?? [], Object.values(reported)), [poll.data, reported]);

  const value = useMemo<ActiveSessionsValue>(
    () => ({ running, error: poll.error, refresh: poll.refresh, update }),
    [running, poll.error, poll.refresh, update],
  );
  return <Ctx.Provider value={value}>{children}</Ctx.Provider>;
}

export function useActiveSessions(): ActiveSessionsValue {
  const v = useContext(Ctx);
  if (!v) throw new Error('useActiveSessions must be used inside ActiveSessionsProvider');
  return v;
}
