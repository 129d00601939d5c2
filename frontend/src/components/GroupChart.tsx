import { useEffect, useRef } from 'react';
import uPlot from 'uplot';
import { rollingWindow } from '../lib/rollingWindow';
import 'uplot/dist/uPlot.min.css';
import type { Columns } from '../lib/channelBuffer';
import { channelInfo, type ChartSpec } from '../lib/channels';

const HEIGHT = 250;
const MIN_FRAME_MS = 50;
const AXIS_FONT = '15px system-ui, sans-serif';
const LABEL_FONT = '700 15px system-ui, sans-serif';
/** Series colours; the dash pattern tells lines apart too. */
export const SERIES_COLORS = ['#0b4fc4', '#d06a00', '#12733a', '#6b3fd4', '#b3141b', '#3b4657'];

/** What a live chart reads: a rolling buffer (or anything with a version and columns). */
export interface ChartSource {
  readonly version: number;
  readonly total: number;
  readonly windowS: number;
  columns(series: readonly { channel: string; factor?: number }[]): Columns;
}

function makeOptions(spec: ChartSpec, width: number, windowS: number): uPlot.Options {
  const axisCommon = { font: AXIS_FONT, labelFont: LABEL_FONT, stroke: '#0b1220', size: 64, labelSize: 26 };
  const scales: uPlot.Scales = {
    x: {
      time: false,
      // A fixed-width window: fills from the left, then scrolls with the newest sample.
      range: rollingWindow(windowS),
    },
    y: { auto: true },
  };
  const axes: uPlot.Axis[] = [
    { ...axisCommon, label: 'time [s]', size: 44 },
    { ...axisCommon, scale: 'y', label: spec.left.label },
  ];
  if (spec.right) {
    scales.y2 = { auto: true };
    axes.push({ ...axisCommon, scale: 'y2', side: 1, label: spec.right.label, grid: { show: false } });
  }
  return {
    width,
    height: HEIGHT,
    cursor: { drag: { x: false, y: false } },
    legend: { live: false },
    scales,
    series: [
      { label: 'time [s]' },
      ...spec.series.map((s, i) => {
        const unit = channelInfo(s.channel).unit;
        return {
          label: unit ? `${s.label} [${unit}]` : s.label,
          scale: s.scale,
          stroke: SERIES_COLORS[i % SERIES_COLORS.length],
          width: i === 0 ? 3 : 2,
          ...(s.dash ? { dash: s.dash } : {}),
        };
      }),
    ],
    axes,
  };
}

/**
 * One live chart of a {@link ChartSpec}: redraws on animation frames (at most
 * 20 a second) only when the source changed; stops drawing while `frozen`. `data-samples` counts
 * the samples received.
 */
export function GroupChart({ spec, source, frozen }: { spec: ChartSpec; source: ChartSource; frozen: boolean }) {
  const containerRef = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);
  const series = spec.series.map((s) => ({ channel: s.channel, factor: channelInfo(s.channel).factor }));
  const seriesRef = useRef(series);
  seriesRef.current = series;
  const key = spec.series.map((s) => `${s.channel}:${s.scale}`).join(',');

  useEffect(() => {
    const el = containerRef.current;
    if (!el) return;
    const plot = new uPlot(makeOptions(spec, el.clientWidth || 800, source.windowS), source.columns(seriesRef.current), el);
    plotRef.current = plot;
    el.dataset.samples = String(source.total);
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
    // Rebuilt when the series change; the spec object itself may be recreated per render.
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [source, key]);

  useEffect(() => {
    const el = containerRef.current;
    let drawn = -1;
    let raf = 0;
    const draw = () => {
      const plot = plotRef.current;
      if (plot && el && source.version !== drawn) {
        drawn = source.version;
        plot.setData(source.columns(seriesRef.current));
        el.dataset.samples = String(source.total);
      }
    };
    let last = 0;
    const tick = (now: number) => {
      // A few charts on one page: 20 redraws a second are smooth enough for a 10 s
      // window and leave the CPU to the machine's control loops.
      if (now - last >= MIN_FRAME_MS) {
        last = now;
        draw();
      }
      raf = requestAnimationFrame(tick);
    };
    if (frozen) draw();
    else raf = requestAnimationFrame(tick);
    return () => cancelAnimationFrame(raf);
  }, [source, frozen, key]);

  return (
    <figure className="group-chart">
      <figcaption>{spec.title}</figcaption>
      <div ref={containerRef} className="group-plot" data-testid={`live-chart-${spec.id}`} data-samples="0" />
    </figure>
  );
}
