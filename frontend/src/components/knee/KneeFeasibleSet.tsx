import type { FeasibleSetBand } from '../../api/knee';
import type { DesignBand } from '../../api/types';
import { bandTitle, pathMoves, plotFrame, svgPoints, type Point } from '../../lib/kneeAssist';
import { gain, num, percentOfRatio } from '../../lib/kneeFormat';
import './kneeAssist.css';

const WIDTH = 300;
const HEIGHT = 200;
const MARGIN = 14;

function Marker({ kind, x, y }: { kind: 'unassisted' | 'designed' | 'current'; x: number; y: number }) {
  if (kind === 'unassisted') return <circle className="fs-unassisted" cx={x} cy={y} r={6} />;
  if (kind === 'designed') return <circle className="fs-designed" cx={x} cy={y} r={6} />;
  const r = 8;
  return <polygon className="fs-current" points={`${x},${y - r} ${x + r},${y} ${x},${y + r} ${x - r},${y}`} />;
}

function same(a: Point | undefined, b: Point): boolean {
  return a !== undefined && Math.abs(a.alpha - b.alpha) < 1e-12 && Math.abs(a.beta - b.beta) < 1e-12;
}

function BandPlot({ set, title }: { set: FeasibleSetBand; title: string }) {
  const points: Point[] = [set.unassisted, set.designed, ...(set.current ? [set.current] : [])];
  const f = plotFrame(set.boundary, [...points, ...set.schedule_path.alpha.map((a, i) => ({ alpha: a, beta: set.schedule_path.beta[i]! }))], WIDTH, HEIGHT, MARGIN);
  const current = set.current && !same(set.designed, set.current) ? set.current : undefined;
  const label =
    `${title}. Shaded: the settings that keep the knee stable and the help comfortable. ` +
    `Open circle: no help; filled circle: the help designed for this patient` +
    (current ? '; diamond: the help in use now.' : '.');
  return (
    <figure
      className="fs-band"
      data-testid={`feasible-set-${set.name}`}
      data-vertices={set.boundary.alpha.length}
      data-current-alpha={set.current?.alpha ?? ''}
    >
      <figcaption>{title}</figcaption>
      <svg viewBox={`0 0 ${WIDTH} ${HEIGHT}`} width="100%" role="img" aria-label={label}>
        <rect className="fs-frame" x={0.5} y={0.5} width={WIDTH - 1} height={HEIGHT - 1} />
        <polygon className="fs-region" points={svgPoints(f, set.boundary.alpha, set.boundary.beta)} />
        <polyline className="fs-path" points={svgPoints(f, set.schedule_path.alpha, set.schedule_path.beta)} />
        <Marker kind="unassisted" x={f.x(set.unassisted.alpha)} y={f.y(set.unassisted.beta)} />
        <Marker kind="designed" x={f.x(set.designed.alpha)} y={f.y(set.designed.beta)} />
        {current && <Marker kind="current" x={f.x(current.alpha)} y={f.y(current.beta)} />}
        <text className="fs-axis" x={WIDTH - MARGIN} y={HEIGHT - 4} textAnchor="end">
          α: softer knee →
        </text>
        <text className="fs-axis" x={4} y={MARGIN} textAnchor="start">
          ↑ β: less damping
        </text>
      </svg>
    </figure>
  );
}

/**
 * The feasible (α, β) set of eq. 36 for each band of the fuzzy schedule, drawn with the
 * unassisted point, the designed rule, the schedule's path as the movement speeds up,
 * and (live) the gains in use. No numbers: those are in {@link FeasibleSetDetails}.
 */
export function KneeFeasibleSet({ sets, testId = 'knee-feasible-set' }: { sets: FeasibleSetBand[]; testId?: string }) {
  return (
    <div data-testid={testId}>
      <div className="fs-bands">
        {sets.map((s, i) => (
          <BandPlot key={s.name} set={s} title={bandTitle(s, i === 0, i === sets.length - 1)} />
        ))}
      </div>
      <ul className="fs-legend" aria-hidden="true">
        <li>
          <span className="fs-key fs-key-region" /> stable and comfortable settings (eq. 36)
        </li>
        <li>
          <span className="fs-key fs-key-unassisted" /> no help
        </li>
        <li>
          <span className="fs-key fs-key-designed" /> designed help
        </li>
        {sets.some((s) => s.current && !same(s.designed, s.current)) && (
          <li>
            <span className="fs-key fs-key-current" /> help in use now
          </li>
        )}
        {sets.some((s) => pathMoves(s.schedule_path)) && (
          <li>
            <span className="fs-key fs-key-path" /> the schedule as the movement speeds up
          </li>
        )}
      </ul>
    </div>
  );
}

function extent(values: number[]): string {
  return values.length ? `${gain(Math.min(...values))} … ${gain(Math.max(...values))}` : '—';
}

/** The numbers behind the plots: per band its frequencies [rad/s] and the gains α, β [s]. */
export function FeasibleSetDetails({ sets, bands }: { sets: FeasibleSetBand[]; bands?: DesignBand[] }) {
  return (
    <div className="table-wrap">
      <table className="table table-compact" data-testid="feasible-set-details">
        <caption className="muted table-caption">
          Eq. 36 per band on its rule&apos;s membership support; x_md = α x_h + β ẋ_h (eq. 34)
        </caption>
        <thead>
          <tr>
            <th scope="col">Band</th>
            <th scope="col" className="num">ω [rad/s]</th>
            <th scope="col" className="num">checked on [rad/s]</th>
            <th scope="col" className="num">designed α</th>
            <th scope="col" className="num">designed β [s]</th>
            <th scope="col" className="num">in use α</th>
            <th scope="col" className="num">in use β [s]</th>
            <th scope="col" className="num">α in the set</th>
            <th scope="col" className="num">β in the set [s]</th>
            <th scope="col" className="num">assistance ratio</th>
          </tr>
        </thead>
        <tbody>
          {sets.map((s) => {
            const band = bands?.find((b) => b.name === s.name);
            const now = s.current ?? s.designed;
            return (
              <tr key={s.name} data-testid={`feasible-set-row-${s.name}`}>
                <th scope="row">{s.name}</th>
                <td className="num">
                  {num(s.w_lo_rad_s, 2)}–{num(s.w_hi_rad_s, 2)}
                </td>
                <td className="num">
                  {num(s.constraint_range_rad_s[0], 2)}–{num(s.constraint_range_rad_s[1], 2)}
                </td>
                <td className="num">{gain(s.designed.alpha)}</td>
                <td className="num">{gain(s.designed.beta)}</td>
                <td className="num" data-testid={`feasible-set-alpha-now-${s.name}`}>
                  {gain(now.alpha)}
                </td>
                <td className="num">{gain(now.beta)}</td>
                <td className="num">{extent(s.boundary.alpha)}</td>
                <td className="num">{extent(s.boundary.beta)}</td>
                <td className="num">{band ? percentOfRatio(band.assistance_ratio) : '—'}</td>
              </tr>
            );
          })}
        </tbody>
      </table>
    </div>
  );
}
