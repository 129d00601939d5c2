import { useEffect, useRef } from 'react';
import uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import type { RecordingEvent } from '../api/recordTypes';
import type { TimeWindow } from '../lib/reviewWindow';

const HEIGHT = 220;
const AXIS_FONT = '15px system-ui, sans-serif';
const LABEL_FONT = '700 15px system-ui, sans-serif';
export const REVIEW_SYNC_KEY = 'review';

/** Marker colour per event kind; also told apart by dash pattern and the label. */
export const EVENT_STYLE: Record<string, { color: string; dash: number[] }> = {
  start: { color: '#12733a', dash: [] },
  stop: { color: '#3b4657', dash: [] },
  estop: { color: '#d01920', dash: [] },
  fault: { color: '#d01920', dash: [6, 4] },
  gain_change: { color: '#6b3fd4', dash: [2, 3] },
};
const EVENT_FALLBACK = { color: '#8a4b00', dash: [8, 3, 2, 3] };

export type ChartColumns = [number[], (number | null)[], (number | null)[], (number | null)[]];

function eventsPlugin(eventsRef: { current: RecordingEvent[] }): uPlot.Plugin {
  return {
    hooks: {
      draw: (u) => {
        const { ctx } = u;
        const { left, top, width, height } = u.bbox;
        const xMin = u.scales.x?.min ?? 0;
        const xMax = u.scales.x?.max ?? 0;
        const dpr = uPlot.pxRatio;
        ctx.save();
        ctx.beginPath();
        ctx.rect(left, top, width, height);
        ctx.clip();
        ctx.font = `${Math.round(12 * dpr)}px system-ui, sans-serif`;
        ctx.textBaseline = 'top';
        ctx.textAlign = 'left';
        for (const ev of eventsRef.current) {
          if (ev.t_s < xMin || ev.t_s > xMax) continue;
          const style = EVENT_STYLE[ev.kind] ?? EVENT_FALLBACK;
          const x = Math.round(u.valToPos(ev.t_s, 'x', true));
          ctx.strokeStyle = style.color;
          ctx.fillStyle = style.color;
          ctx.lineWidth = 2 * dpr;
          ctx.setLineDash(style.dash.map((d) => d * dpr));
          ctx.beginPath();
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + height);
          ctx.stroke();
          ctx.fillText(ev.kind, x + 4 * dpr, top + 2 * dpr);
        }
        ctx.restore();
      },
    },
  };
}

/**
 * One recorded channel: mean line with a min–max band (the server's
 * decimation envelope). Drag across to zoom, double-click to show everything;
 * the owner refetches data for the window and passes it back in.
 */
export function ReviewChart({
  channel,
  label,
  unit,
  color,
  data,
  view,
  events,
  onZoom,
  onReset,
}: {
  channel: string;
  label: string;
  unit: string;
  color: string;
  data: ChartColumns;
  view: TimeWindow;
  events: RecordingEvent[];
  onZoom: (w: TimeWindow) => void;
  onReset: () => void;
}) {
  const containerRef = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);
  const viewRef = useRef(view);
  viewRef.current = view;
  const eventsRef = useRef(events);
  eventsRef.current = events;
  const handlers = useRef({ onZoom, onReset });
  handlers.current = { onZoom, onReset };

  useEffect(() => {
    const el = containerRef.current;
    if (!el) return;
    const axisCommon = { font: AXIS_FONT, labelFont: LABEL_FONT, stroke: '#0b1220', labelSize: 24 };
    const opts: uPlot.Options = {
      width: el.clientWidth || 800,
      height: HEIGHT,
      cursor: {
        // A horizontal crosshair synced across charts of different units would mean nothing.
        y: false,
        drag: { x: true, y: false, setScale: false },
        sync: { key: REVIEW_SYNC_KEY, setSeries: false },
        bind: {
          dblclick: () => () => {
            handlers.current.onReset();
            return null;
          },
        },
      },
      legend: { live: true },
      scales: {
        x: { time: false, range: () => [viewRef.current.t0, viewRef.current.t1] },
        y: { auto: true },
      },
      series: [
        { label: 'time [s]', value: (_u, v) => (v == null ? '—' : v.toFixed(3)) },
        { label: `mean [${unit}]`, stroke: color, width: 2 },
        { label: 'min', stroke: `${color}88`, width: 1 },
        { label: 'max', stroke: `${color}88`, width: 1 },
      ],
      bands: [{ series: [3, 2], fill: `${color}22` }],
      axes: [
        { ...axisCommon, label: 'time [s]', size: 44 },
        { ...axisCommon, label: `${unit}`, size: 72 },
      ],
      hooks: {
        setSelect: [
          (u) => {
            const { left, width } = u.select;
            if (width < 3) return;
            const t0 = u.posToVal(left, 'x');
            const t1 = u.posToVal(left + width, 'x');
            u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
            handlers.current.onZoom({ t0, t1 });
          },
        ],
      },
      plugins: [eventsPlugin(eventsRef)],
    };
    const plot = new uPlot(opts, data, el);
    plotRef.current = plot;
    const ro = new ResizeObserver(() => {
      const w = el.clientWidth;
      if (w > 0 && w !== plot.width) plot.setSize({ width: w, height: HEIGHT });
    });
    ro.observe(el);
    return () => {
      ro.disconnect();
      plot.destroy();
      plotRef.current = null;
    };
    // Built once per channel; data, view and events arrive through the effects below.
  }, [channel, unit, color]);

  useEffect(() => {
    plotRef.current?.setData(data);
  }, [data]);

  useEffect(() => {
    plotRef.current?.setScale('x', { min: view.t0, max: view.t1 });
  }, [view.t0, view.t1]);

  useEffect(() => {
    plotRef.current?.redraw(false);
  }, [events]);

  return (
    <figure className="review-chart" data-testid={`review-chart-${channel}`} data-points={data[0].length}>
      <figcaption>
        <strong>{label}</strong> <span className="muted">[{unit}]</span> <span className="mono muted">{channel}</span>
      </figcaption>
      <div ref={containerRef} className="review-plot" />
    </figure>
  );
}
