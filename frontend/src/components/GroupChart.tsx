import { useEffect, useRef } from 'react';
import type uPlot from 'uplot';
import { rollingWindow } from '../lib/rollingWindow';
import 'uplot/dist/uPlot.min.css';
import type { Columns } from '../lib/channelBuffer';
import { channelInfo, type ChartSpec } from '../lib/channels';
import { chartOptions, mountChart } from '../lib/uplotOptions';

const HEIGHT = 250;
const MIN_FRAME_MS = 50;

/** What a live chart reads: a rolling buffer (or anything with a version and columns). */
export interface ChartSource {
  readonly version: number;
  readonly total: number;
  readonly windowS: number;
  columns(series: readonly { channel: string; factor?: number }[]): Columns;
}

function makeOptions(spec: ChartSpec, width: number, windowS: number): uPlot.Options {
  return chartOptions({
    width,
    height: HEIGHT,
    labelSize: 26,
    // A fixed-width window: fills from the left, then scrolls with the newest sample.
    x: { label: 'time', unit: 's', range: rollingWindow(windowS) },
    // The spec's axis labels carry their units.
    yAxes: [
      { key: 'y', label: spec.left.label },
      ...(spec.right ? [{ key: 'y2', label: spec.right.label, side: 'right' as const }] : []),
    ],
    series: spec.series.map((s, i) => ({
      label: s.label,
      unit: channelInfo(s.channel).unit,
      axis: s.scale,
      width: i === 0 ? 3 : 2,
      dash: s.dash,
    })),
  });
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
    const { plot, destroy } = mountChart(
      makeOptions(spec, el.clientWidth || 800, source.windowS),
      source.columns(seriesRef.current),
      el,
    );
    plotRef.current = plot;
    el.dataset.samples = String(source.total);
    return () => {
      destroy();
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
