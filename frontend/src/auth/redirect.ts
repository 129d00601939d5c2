// Where to send the user on a 401, and where to send them back after signing in. Pure.

export const LOGIN_PATH = '/login';
export const DEFAULT_AFTER_LOGIN = '/patients';

export type LoginReason = 'expired' | 'signed-out';

/**
 * A `next` value is only followed when it is a path on this site: it must start
 * with one `/` (not `//host` or `/\host`, which browsers treat as another
 * origin), hold no control characters, and not point at the login page itself.
 */
export function safeNext(raw: string | null | undefined): string {
  if (!raw) return DEFAULT_AFTER_LOGIN;
  if (/[\u0000-\u001f\u007f]/.test(raw)) return DEFAULT_AFTER_LOGIN;
  if (!raw.startsWith('/') || raw.startsWith('//') || raw.startsWith('/\\')) return DEFAULT_AFTER_LOGIN;
  const path = raw.split(/[?#]/, 1)[0] ?? '';
  if (path === LOGIN_PATH || path.startsWith(`${LOGIN_PATH}/`)) return DEFAULT_AFTER_LOGIN;
  return raw;
}

/** The page the user is on, as a `next` value. */
export function pathOf(loc: { pathname: string; search?: string; hash?: string }): string {
  return `${loc.pathname}${loc.search ?? ''}${loc.hash ?? ''}`;
}

/** URL of the login page that returns to `from` afterwards; `from` on the login page itself is dropped. */
export function loginUrl(from: string | null, reason?: LoginReason): string {
  const params = new URLSearchParams();
  if (from) {
    const next = safeNext(from);
    if (next === from && from !== DEFAULT_AFTER_LOGIN) params.set('next', from);
  }
  if (reason) params.set('reason', reason);
  const q = params.toString();
  return q ? `${LOGIN_PATH}?${q}` : LOGIN_PATH;
}

/** True when a 401 should send the user to the login page (not when already there). */
export function shouldRedirectOn401(pathname: string): boolean {
  return pathname !== LOGIN_PATH;
}
