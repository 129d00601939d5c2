import { useEffect, useRef } from 'react';
import 'uplot/dist/uPlot.min.css';
import { chartOptions, mountChart } from '../../lib/uplotOptions';

export interface TraceSeries {
  label: string;
  values: number[];
  color: string;
  /** Told apart by dash pattern too, not by colour alone. */
  dash?: number[];
  width?: number;
  /** `right`: on a second y axis (e.g. force next to displacement). */
  axis?: 'left' | 'right';
}

/**
 * Static line chart of sampled traces (uPlot), rebuilt when the data change.
 * `data-points` on the container is the number of x values drawn.
 */
export function TraceChart({
  x,
  series,
  xLabel = 'time [s]',
  yLabel,
  rightLabel,
  height = 220,
  testId,
}: {
  x: number[];
  series: TraceSeries[];
  xLabel?: string;
  yLabel: string;
  rightLabel?: string;
  height?: number;
  testId?: string;
}) {
  const ref = useRef<HTMLDivElement>(null);

  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const hasRight = series.some((s) => s.axis === 'right');
    const opts = chartOptions({
      width: el.clientWidth || 700,
      height,
      x: { label: xLabel },
      yAxes: [
        { key: 'left', label: yLabel },
        ...(hasRight ? [{ key: 'right', label: rightLabel ?? '', side: 'right' as const }] : []),
      ],
      series: series.map((s) => ({
        label: s.label,
        color: s.color,
        width: s.width,
        dash: s.dash,
        axis: s.axis === 'right' ? 'right' : 'left',
        points: false as const,
      })),
      drag: 'zoom',
    });
    const { destroy } = mountChart(opts, [x, ...series.map((s) => s.values)], el);
    el.dataset.points = String(x.length);
    return destroy;
  }, [x, series, xLabel, yLabel, rightLabel, height]);

  return <div ref={ref} className="ident-trace-chart" data-testid={testId} data-points="0" />;
}
