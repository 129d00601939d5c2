import { ApiError, errorMessage } from '../api/client';

/** "45 s", "1 min", "2 min 5 s" */
export function formatWait(seconds: number): string {
  const s = Math.max(0, Math.ceil(seconds));
  if (s < 60) return `${s} s`;
  const min = Math.floor(s / 60);
  const rest = s % 60;
  return rest ? `${min} min ${rest} s` : `${min} min`;
}

/** When no Retry-After was sent: the server counts failures per minute. */
export const DEFAULT_LOCKOUT_S = 60;

export interface LoginProblem {
  title: string;
  message: string;
  /** ms since epoch before which another try will be refused (429 only) */
  retryAt: number | null;
}

export function loginProblem(err: unknown, nowMs: number = Date.now()): LoginProblem {
  if (err instanceof ApiError) {
    if (err.status === 401) {
      return {
        title: 'Sign-in failed',
        message: 'The username or password is wrong. Check them and try again.',
        retryAt: null,
      };
    }
    if (err.status === 429) {
      const wait = err.retryAfterS ?? DEFAULT_LOCKOUT_S;
      return {
        title: 'Too many failed attempts',
        message: 'Sign-in is blocked for a short while after more than 5 failures in a minute.',
        retryAt: nowMs + wait * 1000,
      };
    }
    if (err.status === 0) return { title: 'Server not reachable', message: err.message, retryAt: null };
    if (err.status === 403) return { title: 'Account not allowed to sign in', message: err.message, retryAt: null };
    return { title: `Sign-in failed (${err.status})`, message: err.message, retryAt: null };
  }
  return { title: 'Sign-in failed', message: errorMessage(err), retryAt: null };
}

/** The line under a 429: counts down, then says it is fine to try again. */
export function retryLine(retryAt: number, nowMs: number = Date.now()): string {
  const left = (retryAt - nowMs) / 1000;
  if (left <= 0) return 'You can try again now.';
  const at = new Date(retryAt).toLocaleTimeString([], { hour: '2-digit', minute: '2-digit', second: '2-digit' });
  return `Try again in ${formatWait(left)} (at ${at}).`;
}
