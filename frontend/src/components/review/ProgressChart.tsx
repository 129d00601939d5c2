import { useEffect, useRef } from 'react';
import 'uplot/dist/uPlot.min.css';
import { chartOptions, mountChart } from '../../lib/uplotOptions';

const HEIGHT = 200;
const COLORS = ['#0b4fc4', '#b35c00', '#12733a', '#6b3fd4'];

const DAY_S = 86_400;

/** The dates shown: the visits with a margin (a day either side of a single visit, not uPlot's years). */
export function visitRange(xs: number[]): [number, number] {
  if (xs.length === 0) return [0, DAY_S];
  const min = Math.min(...xs);
  const max = Math.max(...xs);
  const pad = max > min ? 0.05 * (max - min) : DAY_S;
  return [min - pad, max + pad];
}

export interface ProgressLine {
  label: string;
  values: (number | null)[];
}

/** One figure over the visits: a point per session (by date), joined by a line; gaps where a session has none. */
export function ProgressChart({
  title,
  unit,
  xs,
  lines,
  testId,
}: {
  title: string;
  unit: string;
  xs: number[];
  lines: ProgressLine[];
  testId: string;
}) {
  const ref = useRef<HTMLDivElement>(null);
  const key = lines.map((l) => l.label).join('|');
  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const opts = chartOptions({
      width: el.clientWidth || 600,
      height: HEIGHT,
      // Dates, no title; two lines of ticks: the time and the date.
      x: { time: true, range: visitRange(xs), size: 60 },
      yAxes: [{ label: unit, size: 72 }],
      series: lines.map((l) => ({ label: l.label, unit, spanGaps: true, points: 9 })),
      palette: COLORS,
      crosshairY: false,
      legend: lines.length > 1 ? 'live' : 'hidden', // one line: the caption names it
    });
    const { destroy } = mountChart(opts, [xs, ...lines.map((l) => l.values)], el);
    return destroy;
    // Rebuilt when the data change: a progress page has a few points, not a stream.
  }, [xs, key, unit, lines]);
  return (
    <figure className="review-chart" data-testid={testId} data-points={xs.length}>
      <figcaption>
        <strong>{title}</strong> <span className="muted">[{unit}]</span>
      </figcaption>
      <div ref={ref} className="review-plot" />
    </figure>
  );
}
