import { describe, expect, it } from 'vitest';
import { START_TIMEOUT_MS, viewerState, type Viewer3DInfo } from './viewer3d';

const info = (running: boolean, available = true): Viewer3DInfo => ({
  url: '/api/viewer3d/page/?websocket=ws://clinic.example:8000/api/viewer3d/ws/abc',
  direct_url: 'http://127.0.0.1:8081/?websocket=ws://127.0.0.1:8081/sessions/abc',
  available,
  running,
  port: 8081,
  viewers: 0,
  sessions: {},
  relays: { open: 0, opened: 0, refused: 0, too_slow: 0, gui_dropped: 0 },
});

describe('viewerState', () => {
  it('shows the page once the viewer runs, with the URL the backend built', () => {
    expect(viewerState(info(true), 0)).toEqual({ kind: 'ready', url: info(true).url });
  });

  it('opens the proxied page, never the viewer process directly', () => {
    const state = viewerState(info(true), 0);
    expect(state.kind === 'ready' && state.url).toBe(info(true).url);
    expect(state.kind === 'ready' && state.url.includes(':8081')).toBe(false);
  });

  it('waits while the viewer starts, then says it did not come', () => {
    expect(viewerState(null, 0).kind).toBe('starting');
    expect(viewerState(info(false), START_TIMEOUT_MS - 1).kind).toBe('starting');
    expect(viewerState(info(false), START_TIMEOUT_MS).kind).toBe('error');
  });

  it('says at once when the backend has no viewer', () => {
    expect(viewerState(info(false, false), 0).kind).toBe('error');
  });

  it('shows a running viewer even after a slow start', () => {
    expect(viewerState(info(true), 10 * START_TIMEOUT_MS).kind).toBe('ready');
  });
});
