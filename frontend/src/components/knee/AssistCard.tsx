import { useEffect, useState } from 'react';
import { errorMessage } from '../../api/client';
import { knee } from '../../api/knee';
import type { SessionAssist, SessionRead } from '../../api/types';
import type { RollingChannelBuffer } from '../../lib/channelBuffer';
import { bandIndex } from '../../lib/channels';
import { gain, num, percentOfRatio } from '../../lib/kneeFormat';
import { Card } from '../Card';

const REFRESH_MS = 250;

/**
 * The knee session's current band and gains: the estimated movement frequency
 * and the gains in use (from the live telemetry), and the bands of the design
 * checked at start with the current one marked.
 */
export function AssistCard({ session, buffer }: { session: SessionRead; buffer: RollingChannelBuffer }) {
  const [stored, setStored] = useState<SessionAssist | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [now, setNow] = useState<{ omega: number | null; alpha: number | null; beta: number | null }>({
    omega: null,
    alpha: null,
    beta: null,
  });

  useEffect(() => {
    const ctrl = new AbortController();
    knee
      .sessionAssist(session.id, ctrl.signal)
      .then(setStored)
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setError(errorMessage(err));
      });
    return () => ctrl.abort();
  }, [session.id]);

  useEffect(() => {
    const read = () =>
      setNow({ omega: buffer.latest('omega_hat_rad_s'), alpha: buffer.latest('alpha'), beta: buffer.latest('beta_s') });
    read();
    const timer = setInterval(read, REFRESH_MS);
    return () => clearInterval(timer);
  }, [buffer]);

  const bands = stored?.design?.bands ?? [];
  const current = bandIndex(bands, now.omega !== null && now.omega > 0 ? now.omega : null);
  const assisted = session.mode === 'active-assisted';
  return (
    <Card title="Assistance: current band and gains">
      <div className="assist-layout">
        <dl className="kv" data-testid="assist-now">
          <dt>Estimated frequency ω̂ [rad/s]</dt>
          <dd data-testid="assist-omega">{now.omega === null || now.omega === 0 ? 'not yet known' : num(now.omega, 2)}</dd>
          {assisted && (
            <>
              <dt>Band</dt>
              <dd data-testid="assist-band">{current >= 0 ? bands[current]!.name : '—'}</dd>
            </>
          )}
          <dt>α</dt>
          <dd data-testid="assist-alpha">{gain(now.alpha)}</dd>
          <dt>β [s]</dt>
          <dd data-testid="assist-beta">{gain(now.beta)}</dd>
        </dl>
        {error && <p className="muted">Design not available: {error}</p>}
        {assisted && bands.length > 0 && (
          <div className="table-wrap">
            <table className="table table-compact" data-testid="assist-bands">
              <caption className="muted table-caption">Fuzzy OFAC rules designed for this patient at the start</caption>
              <thead>
                <tr>
                  <th scope="col">Band</th>
                  <th scope="col" className="num">
                    ω [rad/s]
                  </th>
                  <th scope="col" className="num">
                    α
                  </th>
                  <th scope="col" className="num">
                    β [s]
                  </th>
                  <th scope="col" className="num">
                    assistance ratio
                  </th>
                </tr>
              </thead>
              <tbody>
                {bands.map((b, i) => (
                  <tr key={b.name} className={i === current ? 'row-current' : undefined} aria-current={i === current || undefined}>
                    <th scope="row">
                      {b.name}
                      {i === current ? ' ◀ now' : ''}
                    </th>
                    <td className="num">
                      {num(b.w_lo_rad_s, 2)}–{num(b.w_hi_rad_s, 2)}
                    </td>
                    <td className="num">{gain(b.alpha)}</td>
                    <td className="num">{gain(b.beta)}</td>
                    <td className="num">{percentOfRatio(b.assistance_ratio)}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          </div>
        )}
      </div>
    </Card>
  );
}
