import type { EmgMessage, SessionRead, StreamMessage, TelemetrySamples } from './types';

/** ws:// or wss:// URL of a session's telemetry stream, on the page's own origin. */
export function streamUrl(sessionId: string, loc: Pick<Location, 'protocol' | 'host'> = window.location): string {
  const scheme = loc.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${scheme}//${loc.host}/api/sessions/${encodeURIComponent(sessionId)}/stream`;
}

/**
 * Parallel numeric columns with `t_s`, trimmed to the shortest; non-numbers become NaN.
 * Null when `t_s` or every other column is missing (nothing to draw).
 */
export function parseColumns(src: unknown): TelemetrySamples | null {
  if (!src || typeof src !== 'object') return null;
  const cols = src as Record<string, unknown>;
  if (!Array.isArray(cols.t_s)) return null;
  const keys = Object.keys(cols).filter((k) => Array.isArray(cols[k]));
  if (keys.length < 2) return null;
  // Arrays should be equal length; if not, keep only the part all series cover.
  const n = Math.min(...keys.map((k) => (cols[k] as unknown[]).length));
  const out: Record<string, number[]> = {};
  for (const k of keys) out[k] = (cols[k] as unknown[]).slice(0, n).map((v) => (typeof v === 'number' ? v : Number.NaN));
  return out as TelemetrySamples;
}

const count = (v: unknown) => (typeof v === 'number' && Number.isFinite(v) ? v : 0);

/** Parse one stream message; returns null for anything malformed so a bad frame can't crash the page. */
export function parseStreamMessage(raw: string): StreamMessage | null {
  let msg: unknown;
  try {
    msg = JSON.parse(raw);
  } catch {
    return null;
  }
  if (msg === null || typeof msg !== 'object') return null;
  const m = msg as Record<string, unknown>;
  if (m.type === 'session') {
    const s = m.session as Partial<SessionRead> | undefined;
    if (!s || typeof s !== 'object' || typeof s.id !== 'string' || typeof s.state !== 'string') return null;
    return { type: 'session', session: s as SessionRead };
  }
  if (m.type === 'telemetry') {
    const samples = parseColumns(m.samples);
    return samples ? { type: 'telemetry', samples } : null;
  }
  if (m.type === 'emg') {
    const rawCols = parseColumns(m.raw);
    const envelope = parseColumns(m.envelope) ?? ({ t_s: [] } as TelemetrySamples);
    if (!rawCols || !Array.isArray(m.channels)) return null;
    const channels = m.channels.filter((c): c is string => typeof c === 'string');
    return {
      type: 'emg',
      channels,
      unit: typeof m.unit === 'string' ? m.unit : 'V',
      raw: rawCols,
      envelope,
      frames: count(m.frames),
      gaps: count(m.gaps),
      missing_samples: count(m.missing_samples),
      rejected: count(m.rejected),
    };
  }
  return null;
}

export type StreamStatus = 'connecting' | 'open' | 'closed';

export interface StreamHandlers {
  onTelemetry: (samples: TelemetrySamples) => void;
  /** Live EMG (knee exoskeleton sessions). */
  onEmg?: (msg: EmgMessage) => void;
  onSession: (session: SessionRead) => void;
  onStatus: (status: StreamStatus, detail?: string) => void;
}

/**
 * Open a session stream. Deliberately does not reconnect: the server closes the
 * socket when the session ends, and a silent reconnect could hide a real outage.
 */
export function openSessionStream(sessionId: string, handlers: StreamHandlers): { close: () => void } {
  let closedByUs = false;
  const ws = new WebSocket(streamUrl(sessionId));
  handlers.onStatus('connecting');
  ws.onopen = () => handlers.onStatus('open');
  ws.onmessage = (ev: MessageEvent) => {
    if (typeof ev.data !== 'string') return;
    const msg = parseStreamMessage(ev.data);
    if (!msg) return;
    if (msg.type === 'telemetry') handlers.onTelemetry(msg.samples);
    else if (msg.type === 'emg') handlers.onEmg?.(msg);
    else handlers.onSession(msg.session);
  };
  ws.onclose = (ev: CloseEvent) => {
    if (closedByUs) return;
    handlers.onStatus('closed', ev.reason || (ev.code === 1000 ? '' : `code ${ev.code}`));
  };
  return {
    close: () => {
      closedByUs = true;
      ws.close();
    },
  };
}
