import type { SessionRead, StreamMessage, TelemetrySamples } from './types';

/** ws:// or wss:// URL of a session's telemetry stream, on the page's own origin. */
export function streamUrl(sessionId: string, loc: Pick<Location, 'protocol' | 'host'> = window.location): string {
  const scheme = loc.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${scheme}//${loc.host}/api/sessions/${encodeURIComponent(sessionId)}/stream`;
}

const SAMPLE_KEYS = ['t_s', 'x_d_m', 'x_c_m', 'x_m', 'force_N'] as const;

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
    const src = m.samples as Record<string, unknown> | undefined;
    if (!src || typeof src !== 'object') return null;
    if (!SAMPLE_KEYS.every((k) => Array.isArray(src[k]))) return null;
    // Arrays should be equal length; if not, keep only the part all series cover.
    const n = Math.min(...SAMPLE_KEYS.map((k) => (src[k] as unknown[]).length));
    const pick = (k: (typeof SAMPLE_KEYS)[number]) =>
      (src[k] as unknown[]).slice(0, n).map((v) => (typeof v === 'number' ? v : Number.NaN));
    const samples: TelemetrySamples = {
      t_s: pick('t_s'),
      x_d_m: pick('x_d_m'),
      x_c_m: pick('x_c_m'),
      x_m: pick('x_m'),
      force_N: pick('force_N'),
    };
    return { type: 'telemetry', samples };
  }
  return null;
}

export type StreamStatus = 'connecting' | 'open' | 'closed';

export interface StreamHandlers {
  onTelemetry: (samples: TelemetrySamples) => void;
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
