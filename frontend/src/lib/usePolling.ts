import { useCallback, useEffect, useRef, useState } from 'react';
import { errorMessage } from '../api/client';

export interface PollState<T> {
  data: T | undefined;
  error: string | null;
  /** When the last successful answer arrived (ms since epoch). */
  updatedAt: number | null;
  refresh: () => void;
}

/**
 * Call `load` now and every `intervalMs`, never overlapping requests, and keep the
 * last good data when a poll fails (the error is reported alongside).
 */
export function usePolling<T>(load: (signal: AbortSignal) => Promise<T>, intervalMs: number): PollState<T> {
  const [data, setData] = useState<T | undefined>(undefined);
  const [error, setError] = useState<string | null>(null);
  const [updatedAt, setUpdatedAt] = useState<number | null>(null);
  const [nonce, setNonce] = useState(0);
  const loadRef = useRef(load);
  loadRef.current = load;

  useEffect(() => {
    const ctrl = new AbortController();
    let timer: ReturnType<typeof setTimeout> | undefined;
    const run = async () => {
      try {
        const result = await loadRef.current(ctrl.signal);
        if (ctrl.signal.aborted) return;
        setData(result);
        setError(null);
        setUpdatedAt(Date.now());
      } catch (err) {
        if (ctrl.signal.aborted) return;
        setError(errorMessage(err));
      }
      timer = setTimeout(run, intervalMs);
    };
    void run();
    return () => {
      ctrl.abort();
      clearTimeout(timer);
    };
  }, [intervalMs, nonce]);

  const refresh = useCallback(() => setNonce((n) => n + 1), []);
  return { data, error, updatedAt, refresh };
}
