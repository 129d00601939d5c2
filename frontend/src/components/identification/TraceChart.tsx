import { useEffect, useRef } from 'react';
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';

const AXIS_FONT = '15px system-ui, sans-serif';
const LABEL_FONT = '700 15px system-ui, sans-serif';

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
    const axis = { font: AXIS_FONT, labelFont: LABEL_FONT, stroke: '#0b1220', labelSize: 24, size: 64 };
    const hasRight = series.some((s) => s.axis === 'right');
    const opts: uPlot.Options = {
      width: el.clientWidth || 700,
      height,
      cursor: { drag: { x: true, y: false } },
      legend: { live: false },
      scales: { x: { time: false }, left: { auto: true }, right: { auto: true } },
      series: [
        { label: xLabel },
        ...series.map((s) => ({
          label: s.label, stroke: s.color, width: s.width ?? 2, dash: s.dash, scale: s.axis === 'right' ? 'right' : 'left',
          points: { show: false },
        })),
      ],
      axes: [
        { ...axis, label: xLabel, size: 44 },
        { ...axis, scale: 'left', label: yLabel },
        ...(hasRight ? [{ ...axis, scale: 'right', side: 1 as const, label: rightLabel ?? '', grid: { show: false } }] : []),
      ],
    };
    const plot = new uPlot(opts, [x, ...series.map((s) => s.values)], el);
    el.dataset.points = String(x.length);
    const ro = new ResizeObserver(() => {
      const w = el.clientWidth;
      if (w > 0 && w !== plot.width) plot.setSize({ width: w, height });
    });
    ro.observe(el);
    return () => {
      ro.disconnect();
      plot.destroy();
    };
  }, [x, series, xLabel, yLabel, rightLabel, height]);

  return <div ref={ref} className="ident-trace-chart" data-testid={testId} data-points="0" />;
}
