import type { Device, Gains, SessionCreate, SessionRead } from './types';

/** Error from the API, carrying the HTTP status (0 = no response) and a readable message. */
export class ApiError extends Error {
  readonly status: number;
  /** From a `Retry-After` header (429, 503): seconds to wait, when the server said. */
  readonly retryAfterS: number | null;
  /** The parsed error body (e.g. FastAPI's `{"detail": [...]}`), for per-field messages. */
  readonly body: unknown;

  constructor(status: number, message: string, retryAfterS: number | null = null, body: unknown = undefined) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.retryAfterS = retryAfterS;
    this.body = body;
  }
}

/**
 * Seconds from a `Retry-After` header: either delay-seconds or an HTTP date.
 * Null when absent or unreadable; never negative.
 */
export function parseRetryAfter(header: string | null, nowMs: number = Date.now()): number | null {
  if (header === null) return null;
  const text = header.trim();
  if (text === '') return null;
  if (/^\d+$/.test(text)) return Number(text);
  const at = Date.parse(text);
  if (Number.isNaN(at)) return null;
  return Math.max(0, Math.ceil((at - nowMs) / 1000));
}

type UnauthorizedHandler = (err: ApiError) => void;
let onUnauthorized: UnauthorizedHandler | null = null;

/**
 * Called on any 401 answer (session expired or never signed in), except from
 * requests made with `authRedirect: false` (sign-in itself, the start-up check).
 * Returns a function that removes the handler.
 */
export function setUnauthorizedHandler(handler: UnauthorizedHandler | null): () => void {
  onUnauthorized = handler;
  return () => {
    if (onUnauthorized === handler) onUnauthorized = null;
  };
}

interface ValidationItem {
  loc?: unknown;
  msg?: unknown;
}

/** Human-readable location of a FastAPI validation error, e.g. "gains → K_ad_N_per_m". */
function formatLoc(loc: unknown): string {
  if (!Array.isArray(loc)) return '';
  // "body" / "query" / "path" prefixes mean nothing to a clinician.
  const parts = loc.map(String);
  if (parts.length > 1 && ['body', 'query', 'path'].includes(parts[0] ?? '')) parts.shift();
  return parts.join(' → ');
}

/**
 * Turn a FastAPI error body into one readable message.
 * Handles `{"detail": "text"}`, `{"detail": [{"loc": [...], "msg": "..."}]}` (422),
 * and anything else by falling back to the HTTP status text.
 */
export function formatErrorDetail(body: unknown, status: number, statusText = ''): string {
  const fallback = `HTTP ${status}${statusText ? ` ${statusText}` : ''}`;
  if (body === null || typeof body !== 'object' || !('detail' in body)) return fallback;
  const detail = (body as { detail: unknown }).detail;
  if (typeof detail === 'string') return detail.trim() || fallback;
  if (Array.isArray(detail)) {
    const lines = detail.map((item: unknown) => {
      if (typeof item === 'string') return item;
      const { loc, msg } = (item ?? {}) as ValidationItem;
      const where = formatLoc(loc);
      const what = typeof msg === 'string' ? msg : JSON.stringify(item);
      return where ? `${where}: ${what}` : what;
    });
    return lines.length ? lines.join('; ') : fallback;
  }
  if (detail !== null && detail !== undefined) return JSON.stringify(detail);
  return fallback;
}

export interface RequestOptions {
  method?: 'GET' | 'POST' | 'PUT' | 'PATCH' | 'DELETE';
  body?: unknown;
  signal?: AbortSignal;
  /** Safety commands must not hang silently; default 8 s. */
  timeoutMs?: number;
  /** false: a 401 is only thrown, not reported to the unauthorized handler. Default true. */
  authRedirect?: boolean;
  /**
   * A timer's poll, not something the user did: sent with `X-Rehab-Background: 1`
   * so the server can leave the inactivity clock alone (otherwise an open tab
   * would keep a session alive for ever).
   */
  background?: boolean;
}

export const BACKGROUND_HEADER = 'X-Rehab-Background';

export async function request<T>(path: string, opts: RequestOptions = {}): Promise<T> {
  const { method = 'GET', body, timeoutMs = 8000, authRedirect = true, background = false } = opts;
  const timeout = AbortSignal.timeout(timeoutMs);
  const signal = opts.signal ? AbortSignal.any([opts.signal, timeout]) : timeout;
  let res: Response;
  try {
    const headers: Record<string, string> = { Accept: 'application/json' };
    if (body !== undefined) headers['Content-Type'] = 'application/json';
    if (background) headers[BACKGROUND_HEADER] = '1';
    res = await fetch(path, {
      method,
      signal,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (err) {
    // Let callers tell their own aborts (unmount) apart from real failures.
    if (opts.signal?.aborted) throw err;
    if (timeout.aborted) throw new ApiError(0, `No answer from the server after ${timeoutMs / 1000} s`);
    throw new ApiError(0, 'Cannot reach the server');
  }

  const text = await res.text();
  let parsed: unknown = undefined;
  if (text) {
    try {
      parsed = JSON.parse(text);
    } catch {
      parsed = undefined;
    }
  }
  if (!res.ok) {
    const err = new ApiError(
      res.status,
      formatErrorDetail(parsed, res.status, res.statusText),
      parseRetryAfter(res.headers.get('Retry-After')),
      parsed,
    );
    if (res.status === 401 && authRedirect) onUnauthorized?.(err);
    throw err;
  }
  if (text && parsed === undefined) throw new ApiError(res.status, 'The server sent a response that is not JSON');
  return parsed as T;
}

export const api = {
  health: (signal?: AbortSignal) => request<{ status: string }>('/api/health', { signal }),
  listDevices: (signal?: AbortSignal, background = false) => request<Device[]>('/api/devices', { signal, background }),
  listSessions: (signal?: AbortSignal, background = false) =>
    request<SessionRead[]>('/api/sessions', { signal, background }),
  getSession: (id: string, signal?: AbortSignal) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}`, { signal }),
  /** Starting takes a while (device query, the knee's design, the worker and recorder processes; the server waits up to 15 s). */
  createSession: (body: SessionCreate) =>
    request<SessionRead>('/api/sessions', {
      method: 'POST',
      body,
      timeoutMs: 25_000,
    }),
  stopSession: (id: string) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}/stop`, { method: 'POST' }),
  estopSession: (id: string) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}/estop`, { method: 'POST' }),
  /** Change a running session's gains: 422 outside the robust region (message names the nearest stable gains), 409 when not running. */
  changeGains: (id: string, gains: Gains) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}/gains`, { method: 'PATCH', body: gains }),
};

/**
 * Per-field messages from a FastAPI 422 body: `loc` `["body", "height_m"]` goes to
 * field `height_m` when `fields` has it. Items that match no field are returned
 * in `rest` as readable lines.
 */
export function fieldErrorsFrom422<F extends string>(
  body: unknown,
  fields: readonly F[],
): { fields: Partial<Record<F, string>>; rest: string[] } {
  const out: { fields: Partial<Record<F, string>>; rest: string[] } = { fields: {}, rest: [] };
  const detail = body !== null && typeof body === 'object' ? (body as { detail?: unknown }).detail : undefined;
  if (!Array.isArray(detail)) return out;
  for (const item of detail) {
    const { loc, msg } = (item ?? {}) as ValidationItem;
    const text = typeof msg === 'string' ? msg : JSON.stringify(item);
    const parts = Array.isArray(loc) ? loc.map(String) : [];
    if (parts.length > 1 && ['body', 'query', 'path'].includes(parts[0] ?? '')) parts.shift();
    const field = parts[0] as F | undefined;
    if (field !== undefined && parts.length === 1 && fields.includes(field) && !out.fields[field]) {
      // Pydantic prefixes custom messages with "Value error, "; not useful to a clinician.
      out.fields[field] = text.replace(/^Value error, /, '');
    } else {
      const where = formatLoc(loc);
      out.rest.push(where ? `${where}: ${text}` : text);
    }
  }
  return out;
}

/** Message for any thrown value, for display. */
export function errorMessage(err: unknown): string {
  if (err instanceof Error) return err.message;
  return String(err);
}
