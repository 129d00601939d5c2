import { useEffect, useRef } from 'react';
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';

const HEIGHT = 200;
const AXIS_FONT = '15px system-ui, sans-serif';
const LABEL_FONT = '700 15px system-ui, sans-serif';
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
    const axis = { font: AXIS_FONT, labelFont: LABEL_FONT, stroke: '#0b1220', labelSize: 24 };
    const opts: uPlot.Options = {
      width: el.clientWidth || 600,
      height: HEIGHT,
      cursor: { y: false, drag: { x: false, y: false } },
      legend: { show: lines.length > 1 }, // one line: the caption names it
      scales: { x: { time: true, auto: false, range: visitRange(xs) }, y: { auto: true } },
      series: [
        {},
        ...lines.map((l, i) => ({
          label: `${l.label} [${unit}]`,
          stroke: COLORS[i % COLORS.length],
          width: 2,
          spanGaps: true,
          points: { show: true, size: 9, fill: COLORS[i % COLORS.length] },
        })),
      ],
      axes: [
        { ...axis, size: 60 }, // two lines: the time and the date
        { ...axis, label: unit, size: 72 },
      ],
    };
    const plot = new uPlot(opts, [xs, ...lines.map((l) => l.values)], el);
    const ro = new ResizeObserver(() => {
      const w = el.clientWidth;
      if (w > 0 && w !== plot.width) plot.setSize({ width: w, height: HEIGHT });
    });
    ro.observe(el);
    return () => {
      ro.disconnect();
      plot.destroy();
    };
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
