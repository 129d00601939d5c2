import { useEffect, useRef } from 'react';
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';

const HEIGHT = 280;
const AXIS_FONT = '15px system-ui, sans-serif';
const LABEL_FONT = '700 15px system-ui, sans-serif';

export interface FrequencySeries {
  label: string;
  values: (number | null)[];
  color: string;
  width?: number;
  dash?: number[];
}

/** Vertical lines at the band edges, labelled. */
function edgesPlugin(edgesRef: { current: { w: number; label: string }[] }): uPlot.Plugin {
  return {
    hooks: {
      draw: (u) => {
        const { ctx } = u;
        const { left, top, width, height } = u.bbox;
        const dpr = uPlot.pxRatio;
        ctx.save();
        ctx.beginPath();
        ctx.rect(left, top, width, height);
        ctx.clip();
        ctx.strokeStyle = '#3b4657';
        ctx.fillStyle = '#3b4657';
        ctx.lineWidth = 1.5 * dpr;
        ctx.setLineDash([6 * dpr, 4 * dpr]);
        ctx.font = `${Math.round(12 * dpr)}px system-ui, sans-serif`;
        ctx.textBaseline = 'top';
        edgesRef.current.forEach((e, i) => {
          const x = Math.round(u.valToPos(e.w, 'x', true));
          ctx.beginPath();
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + height);
          ctx.stroke();
          // Neighbouring edges can be close (the normal band is narrow): the first label
          // left of its line, the next right of its own, on alternate rows.
          const left = i % 2 === 0;
          ctx.textAlign = left ? 'right' : 'left';
          ctx.fillText(e.label, x + (left ? -4 : 4) * dpr, top + (4 + 16 * (i % 2)) * dpr);
        });
        ctx.restore();
      },
    },
  };
}

/**
 * A chart over frequency [rad/s] on a log axis (a Bode plot's layout) with the
 * band edges marked. `data-points` counts the frequencies drawn.
 */
export function FrequencyChart({
  testId,
  title,
  yLabel,
  w,
  series,
  edges,
}: {
  testId: string;
  title: string;
  yLabel: string;
  w: number[];
  series: FrequencySeries[];
  edges: { w: number; label: string }[];
}) {
  const ref = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);
  const edgesRef = useRef(edges);
  edgesRef.current = edges;
  const key = series.map((s) => s.label).join('|');

  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const axis = { font: AXIS_FONT, labelFont: LABEL_FONT, stroke: '#0b1220', labelSize: 26 };
    const plot = new uPlot(
      {
        width: el.clientWidth || 800,
        height: HEIGHT,
        cursor: { drag: { x: false, y: false } },
        legend: { live: true },
        scales: { x: { time: false, distr: 3, log: 10 }, y: { auto: true } },
        series: [
          { label: 'ω [rad/s]', value: (_u, v) => (v == null ? '—' : v.toPrecision(3)) },
          ...series.map((s) => ({
            label: s.label,
            stroke: s.color,
            width: s.width ?? 2,
            ...(s.dash ? { dash: s.dash } : {}),
            value: (_u: uPlot, v: number | null) => (v == null ? '—' : v.toPrecision(4)),
          })),
        ],
        axes: [
          { ...axis, label: 'frequency ω [rad/s]', size: 48 },
          { ...axis, label: yLabel, size: 72 },
        ],
        plugins: [edgesPlugin(edgesRef)],
      },
      [w, ...series.map((s) => s.values)],
      el,
    );
    plotRef.current = plot;
    const ro = new ResizeObserver(() => {
      const width = el.clientWidth;
      if (width > 0 && width !== plot.width) plot.setSize({ width, height: HEIGHT });
    });
    ro.observe(el);
    return () => {
      ro.disconnect();
      plot.destroy();
      plotRef.current = null;
    };
    // Rebuilt when the series change; data updates go through setData below.
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [key, yLabel]);

  useEffect(() => {
    plotRef.current?.setData([w, ...series.map((s) => s.values)]);
  }, [w, series]);

  return (
    <figure className="review-chart" data-testid={testId} data-points={w.length}>
      <figcaption>
        <strong>{title}</strong>
      </figcaption>
      <div ref={ref} className="review-plot" />
    </figure>
  );
}
