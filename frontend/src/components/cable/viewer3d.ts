// The 3-D view of the cable robot: viser's page and its websocket, both through the backend
// (same origin, behind the login; the viewer process itself listens on loopback only).
import { request } from '../../api/client';

/** One session's counters in the viewer process. */
export interface Viewer3DSessionStatus {
  state: string;
  frames: number;
  samples: number;
  rejected: number;
  redraws: number;
  first_t_s: number | null;
  last_t_s: number | null;
  subscribed: boolean;
}

/** The backend's relays of the view (one per open 3-D view, any user). */
export interface Viewer3DRelays {
  open: number;
  opened: number;
  refused: number;
  too_slow: number;
  gui_dropped: number;
}

/** `GET /api/viewer3d` */
export interface Viewer3DInfo {
  /** Same-origin page, `/api/viewer3d/page/?websocket=ws(s)://<this host>/api/viewer3d/ws/<id>`. */
  url: string;
  /** The viewer process itself (loopback): for debugging on the backend machine, never for the iframe. */
  direct_url: string;
  /** viser installed on the backend node. */
  available: boolean;
  running: boolean;
  port: number;
  viewers: number;
  sessions: Record<string, Viewer3DSessionStatus>;
  relays: Viewer3DRelays;
}

export function fetchViewer3D(sessionId: string, signal?: AbortSignal): Promise<Viewer3DInfo> {
  // A timer's poll: it must not keep the sign-in alive.
  return request<Viewer3DInfo>(`/api/viewer3d?session_id=${encodeURIComponent(sessionId)}`, {
    signal,
    background: true,
  });
}

export type ViewerState =
  | { kind: 'starting'; message: string }
  | { kind: 'ready'; url: string }
  | { kind: 'error'; message: string };

/** How long the page waits for the viewer process before saying it is not coming. */
export const START_TIMEOUT_MS = 20_000;

/**
 * What the card shows for the latest answer: the page once the viewer runs,
 * a wait message while it starts (it starts with the first cable session), an
 * error once it has not come for `START_TIMEOUT_MS`.
 */
export function viewerState(info: Viewer3DInfo | null, waitedMs: number): ViewerState {
  if (info?.running) return { kind: 'ready', url: info.url };
  if (info !== null && !info.available) {
    return { kind: 'error', message: 'This backend has no 3-D view (viser is not installed).' };
  }
  if (waitedMs >= START_TIMEOUT_MS) {
    return { kind: 'error', message: 'The 3-D view did not start; the charts above are unaffected.' };
  }
  return { kind: 'starting', message: 'Starting the 3-D view…' };
}
