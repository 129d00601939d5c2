import { useEffect, useState } from 'react';
import { errorMessage } from '../../api/client';
import { Alert, Card } from '../Card';
import { fetchViewer3D, viewerState, type Viewer3DInfo, type ViewerState } from './viewer3d';

const POLL_MS = 1000;

/**
 * The live 3-D view of the cable robot's leg and cables for one session: the
 * viser page in an iframe, served by the backend on this page's origin, its
 * websocket relayed by the backend to the viewer process (which listens on
 * loopback only) for users who may see the session's patient, so a colleague
 * following from another machine sees it too. Thigh and shank, joints, the
 * four anchors and cables (colour and width from the tension), the reference
 * pose ghosted.
 *
 * Mount it on the live page of `device_kind === "cable"` sessions:
 * `{session.device_kind === 'cable' && <Leg3DView sessionId={session.id} />}`
 */
export function Leg3DView({ sessionId, height = 460 }: { sessionId: string; height?: number }) {
  const [state, setState] = useState<ViewerState>(viewerState(null, 0));
  const [error, setError] = useState<string | null>(null);

  useEffect(() => {
    const ctrl = new AbortController();
    const started = Date.now();
    let timer: ReturnType<typeof setTimeout> | undefined;
    const poll = () => {
      fetchViewer3D(sessionId, ctrl.signal)
        .then((info: Viewer3DInfo) => {
          const next = viewerState(info, Date.now() - started);
          setState(next);
          setError(null);
          // The viewer process starts with the first cable session: ask again until it runs.
          if (next.kind === 'starting') timer = setTimeout(poll, POLL_MS);
        })
        .catch((err: unknown) => {
          if (ctrl.signal.aborted) return;
          setError(errorMessage(err));
          timer = setTimeout(poll, POLL_MS);
        });
    };
    poll();
    return () => {
      ctrl.abort();
      if (timer !== undefined) clearTimeout(timer);
    };
  }, [sessionId]);

  return (
    <Card title="3-D view" className="leg-3d-view">
      {error !== null && <Alert tone="warning">{error}</Alert>}
      {state.kind === 'ready' ? (
        <iframe
          data-testid="leg-3d-view"
          title="3-D view of the leg and its cables"
          src={state.url}
          style={{ width: '100%', height, border: 0, display: 'block' }}
          referrerPolicy="no-referrer"
        />
      ) : state.kind === 'error' ? (
        <Alert tone="warning">{state.message}</Alert>
      ) : (
        <p className="muted" data-testid="leg-3d-view-starting">
          {state.message}
        </p>
      )}
    </Card>
  );
}
