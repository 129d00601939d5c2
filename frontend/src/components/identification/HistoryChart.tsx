import type { Identification, ParameterName } from '../../api/identification';
import { historyPoints, historyRange, PARAMETERS, sig, type HistoryPoint } from '../../lib/identification';

const W = 300;
const H = 170;
const PAD = { left: 58, right: 10, top: 12, bottom: 30 };

function Panel({ name, label, unit, points }: { name: ParameterName; label: string; unit: string; points: HistoryPoint[] }) {
  const [y0, y1] = historyRange(points);
  const n = points.length;
  const x = (i: number) => (n <= 1 ? (PAD.left + W - PAD.right) / 2 : PAD.left + (i / (n - 1)) * (W - PAD.left - PAD.right));
  const y = (v: number) => H - PAD.bottom - ((v - y0) / (y1 - y0)) * (H - PAD.top - PAD.bottom);
  const clampY = (v: number) => Math.max(PAD.top, Math.min(H - PAD.bottom, y(v)));
  const ticks = [y0, (y0 + y1) / 2, y1];
  return (
    <figure className="ident-history-panel" data-testid={`history-${name}`} data-points={n}>
      <figcaption>
        <strong>{name}</strong> {label} <span className="muted">[{unit}]</span>
      </figcaption>
      <svg width="100%" viewBox={`0 0 ${W} ${H}`} role="img" aria-label={`${name} across ${n} identifications with ±2σ bars`}>
        {ticks.map((t) => (
          <g key={t}>
            <line x1={PAD.left} x2={W - PAD.right} y1={y(t)} y2={y(t)} className="grid" />
            <text x={PAD.left - 6} y={y(t) + 5} textAnchor="end" className="tick-label">
              {sig(t, 2)}
            </text>
          </g>
        ))}
        {n > 1 && (
          <polyline points={points.map((p, i) => `${x(i)},${y(p.value)}`).join(' ')} className="trend" />
        )}
        {points.map((p, i) => (
          <g key={p.id} className={p.identifiable ? 'visit' : 'visit unidentifiable'}>
            <title>{`${new Date(p.at).toLocaleDateString()} · ${sig(p.value)}${p.lo !== null && p.hi !== null ? ` (${sig(p.lo)} – ${sig(p.hi)})` : ''}${p.identifiable ? '' : ' · unidentifiable'}`}</title>
            {p.lo !== null && p.hi !== null && (
              <>
                <line x1={x(i)} x2={x(i)} y1={clampY(p.lo)} y2={clampY(p.hi)} className="bar" />
                <line x1={x(i) - 5} x2={x(i) + 5} y1={clampY(p.lo)} y2={clampY(p.lo)} className="bar" />
                <line x1={x(i) - 5} x2={x(i) + 5} y1={clampY(p.hi)} y2={clampY(p.hi)} className="bar" />
              </>
            )}
            {p.identifiable ? (
              <circle cx={x(i)} cy={y(p.value)} r={5} className="dot" />
            ) : (
              <path d={`M ${x(i) - 5} ${y(p.value) - 5} l 10 10 m 0 -10 l -10 10`} className="cross" />
            )}
          </g>
        ))}
        {n > 0 && (
          <>
            <text x={x(0)} y={H - 8} textAnchor={n > 1 ? 'start' : 'middle'} className="tick-label">
              {new Date(points[0]!.at).toLocaleDateString()}
            </text>
            {n > 1 && (
              <text x={x(n - 1)} y={H - 8} textAnchor="end" className="tick-label">
                {new Date(points[n - 1]!.at).toLocaleDateString()}
              </text>
            )}
          </>
        )}
      </svg>
    </figure>
  );
}

/** Each parameter across the patient's visits: value, ±2σ bar; a cross where it was unidentifiable. */
export function HistoryChart({ rows }: { rows: Identification[] }) {
  const any = rows.some((r) => r.status === 'done' && r.result);
  if (!any) return <p className="muted" data-testid="history-empty">No finished identification yet.</p>;
  return (
    <div className="ident-history" data-testid="history-chart">
      {PARAMETERS.map((p) => (
        <Panel key={p.name} name={p.name} label={p.label} unit={p.unit} points={historyPoints(rows, p.name)} />
      ))}
    </div>
  );
}
