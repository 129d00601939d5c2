import type { IdentificationResult, ParameterName } from '../../api/identification';
import { barScale, interval, PARAMETERS, percent, sig } from '../../lib/identification';

/**
 * The ±2σ interval relative to the value, each row on the smallest of these
 * scales that holds it (printed next to the bar): a narrow interval stays
 * visible, and an interval wider than ±100 % runs off both ends (red arrows).
 * The truth (when known, on the simulated rig) is the hollow diamond.
 */
function ErrorBar({ value, lo, hi, truth }: { value: number; lo: number | null; hi: number | null; truth?: number }) {
  const W = 170;
  const H = 26;
  const mid = W / 2;
  const span = barScale(value, lo, hi);
  const px = (v: number) => mid + ((v / value - 1) / span) * (W / 2 - 8);
  const clip = (x: number) => Math.max(4, Math.min(W - 4, x));
  const x0 = lo === null ? 4 : clip(px(lo));
  const x1 = hi === null ? W - 4 : clip(px(hi));
  const open = lo === null || hi === null || px(lo) < 4 || px(hi) > W - 4;
  return (
    <span className="ident-errorbar-cell">
      <svg className="ident-errorbar" width={W} height={H} viewBox={`0 0 ${W} ${H}`} aria-hidden="true">
        <line x1={4} x2={W - 4} y1={H / 2} y2={H / 2} className="axis" />
        <line x1={mid} x2={mid} y1={3} y2={H - 3} className="tick" />
        {truth !== undefined && Number.isFinite(truth) && (
          <path d={`M ${clip(px(truth))} ${H / 2 - 8} l 8 8 l -8 8 l -8 -8 z`} className="truth" />
        )}
        <line x1={x0} x2={x1} y1={H / 2} y2={H / 2} className={open ? 'bar open' : 'bar'} />
        {!open && <line x1={x0} x2={x0} y1={5} y2={H - 5} className="bar" />}
        {!open && <line x1={x1} x2={x1} y1={5} y2={H - 5} className="bar" />}
        {open && <path d={`M ${x0 + 7} 7 L ${x0} ${H / 2} L ${x0 + 7} ${H - 7}`} className="bar arrow" />}
        {open && <path d={`M ${x1 - 7} 7 L ${x1} ${H / 2} L ${x1 - 7} ${H - 7}`} className="bar arrow" />}
        <circle cx={mid} cy={H / 2} r={3.5} className="dot" />
      </svg>
      <span className="muted ident-errorbar-scale">±{Math.round(span * 100)} %</span>
    </span>
  );
}

export function ParameterTable({ result }: { result: IdentificationResult }) {
  const truth = result.rig?.truth ?? null;
  const threshold = result.unidentifiable_threshold_rel_std;
  return (
    <div className="table-wrap">
      <table className="table ident-params" data-testid="param-table">
        <thead>
          <tr>
            <th>Parameter</th>
            <th className="num">Value</th>
            <th className="num">± 2σ</th>
            <th>Unit</th>
            <th>± 2σ around the value (row scale)</th>
            <th className="num" title="relative standard error from the data alone, without the inertia prior">data σ/value</th>
            <th>Identifiable?</th>
            {truth && <th className="num">Truth (simulated)</th>}
          </tr>
        </thead>
        <tbody>
          {PARAMETERS.map(({ name, label, unit }) => {
            const p = result.parameters[name as ParameterName];
            if (!p) return null;
            const iv = interval(p);
            return (
              <tr key={name} data-testid={`param-row-${name}`} data-identifiable={String(p.identifiable)}
                className={p.identifiable ? undefined : 'unidentifiable'}>
                <th scope="row">
                  <span className="param-name">{name}</span> <span className="muted">{label}</span>
                </th>
                <td className="num">{sig(p.value)}</td>
                <td className="num">{p.std === null ? '—' : `± ${sig(2 * p.std, 2)}`}</td>
                <td>{unit}</td>
                <td>
                  <ErrorBar value={p.value} lo={iv?.lo ?? null} hi={iv?.hi ?? null} truth={truth?.[name as ParameterName]} />
                </td>
                <td className="num">{percent(p.data_rel_std, p.data_rel_std !== null && p.data_rel_std < 0.1 ? 1 : 0)}</td>
                <td>
                  {p.identifiable ? (
                    <span className="badge badge-ok">identified</span>
                  ) : (
                    <span className="badge badge-danger" data-testid={`param-unidentifiable-${name}`}
                      title={`the data alone leave ${percent(p.data_rel_std)} relative error (threshold ${percent(threshold)}); the value is the prior's or a guess`}>
                      unidentifiable
                    </span>
                  )}
                </td>
                {truth && <td className="num">{sig(truth[name as ParameterName])}</td>}
              </tr>
            );
          })}
        </tbody>
      </table>
    </div>
  );
}
