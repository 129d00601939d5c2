import { useEffect, useRef } from 'react';
import type uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import type { RecordingEvent } from '../api/recordTypes';
import type { TimeWindow } from '../lib/reviewWindow';
import { chartOptions, fixedValue, mountChart, type Marker } from '../lib/uplotOptions';

const HEIGHT = 220;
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

/** The events as marker lines: the kind's colour and dash, its name as the label. */
function eventMarkers(events: RecordingEvent[]): Marker[] {
  return events.map((ev) => {
    const style = EVENT_STYLE[ev.kind] ?? EVENT_FALLBACK;
    return { x: ev.t_s, label: ev.kind, color: style.color, dash: style.dash };
  });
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
    const opts = chartOptions({
      width: el.clientWidth || 800,
      height: HEIGHT,
      x: { label: 'time', unit: 's', range: () => [viewRef.current.t0, viewRef.current.t1], value: fixedValue(3) },
      yAxes: [{ label: unit, size: 72 }],
      series: [
        { label: 'mean', unit, color, width: 2 },
        { label: 'min', color: `${color}88`, width: 1 },
        { label: 'max', color: `${color}88`, width: 1 },
      ],
      bands: [{ series: [3, 2], fill: `${color}22` }],
      // A horizontal crosshair synced across charts of different units would mean nothing.
      crosshairY: false,
      drag: 'select',
      cursor: {
        sync: { key: REVIEW_SYNC_KEY, setSeries: false },
        bind: {
          dblclick: () => () => {
            handlers.current.onReset();
            return null;
          },
        },
      },
      legend: 'live',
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
      markers: () => eventMarkers(eventsRef.current),
    });
    const { plot, destroy } = mountChart(opts, data, el);
    plotRef.current = plot;
    return () => {
      destroy();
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
