import type { Device, SessionCreate, SessionRead } from './types';

/** Error from the API, carrying the HTTP status (0 = no response) and a readable message. */
export class ApiError extends Error {
  readonly status: number;

  constructor(status: number, message: string) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
  }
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
  method?: 'GET' | 'POST';
  body?: unknown;
  signal?: AbortSignal;
  /** Safety commands must not hang silently; default 8 s. */
  timeoutMs?: number;
}

export async function request<T>(path: string, opts: RequestOptions = {}): Promise<T> {
  const { method = 'GET', body, timeoutMs = 8000 } = opts;
  const timeout = AbortSignal.timeout(timeoutMs);
  const signal = opts.signal ? AbortSignal.any([opts.signal, timeout]) : timeout;
  let res: Response;
  try {
    res = await fetch(path, {
      method,
      signal,
      headers: body === undefined ? { Accept: 'application/json' } : { Accept: 'application/json', 'Content-Type': 'application/json' },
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
  if (!res.ok) throw new ApiError(res.status, formatErrorDetail(parsed, res.status, res.statusText));
  if (text && parsed === undefined) throw new ApiError(res.status, 'The server sent a response that is not JSON');
  return parsed as T;
}

export const api = {
  health: (signal?: AbortSignal) => request<{ status: string }>('/api/health', { signal }),
  listDevices: (signal?: AbortSignal) => request<Device[]>('/api/devices', { signal }),
  listSessions: (signal?: AbortSignal) => request<SessionRead[]>('/api/sessions', { signal }),
  getSession: (id: string, signal?: AbortSignal) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}`, { signal }),
  createSession: (body: SessionCreate) => request<SessionRead>('/api/sessions', { method: 'POST', body }),
  stopSession: (id: string) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}/stop`, { method: 'POST' }),
  estopSession: (id: string) =>
    request<SessionRead>(`/api/sessions/${encodeURIComponent(id)}/estop`, { method: 'POST' }),
};

/** Message for any thrown value, for display. */
export function errorMessage(err: unknown): string {
  if (err instanceof Error) return err.message;
  return String(err);
}
