import { useEffect, useRef } from 'react';
import type uPlot from 'uplot';
import { rollingWindow } from '../lib/rollingWindow';
import 'uplot/dist/uPlot.min.css';
import { PNEUMATIC_SERIES, type RollingChannelBuffer } from '../lib/channelBuffer';
import { chartOptions, cssVar, mountChart } from '../lib/uplotOptions';

const HEIGHT = 400;

function makeOptions(width: number, windowS: number): uPlot.Options {
  return chartOptions({
    width,
    height: HEIGHT,
    fontSize: 16,
    labelSize: 28,
    // Live data: no zoom-by-drag (the builder's default), which would fight the rolling window.
    // A fixed-width window: fills from the left, then scrolls with the newest sample.
    x: { label: 'time', unit: 's', size: 48, range: rollingWindow(windowS) },
    yAxes: [
      { key: 'mm', label: 'position', unit: 'mm' },
      { key: 'N', label: 'force', unit: 'N', side: 'right' },
    ],
    series: [
      { label: 'x_d desired', unit: 'mm', color: cssVar('--c-series-xd', '#6b3fd4'), dash: [12, 6] },
      { label: 'x_c commanded', unit: 'mm', color: cssVar('--c-series-xc', '#d06a00'), dash: [3, 5] },
      { label: 'x measured', unit: 'mm', color: cssVar('--c-series-x', '#0b4fc4'), width: 3 },
      { label: 'force', unit: 'N', axis: 'N', color: cssVar('--c-series-f', '#12733a'), dash: [16, 4, 3, 4] },
    ],
  });
}

/**
 * Rolling telemetry chart. The owner pushes samples into `buffer`; this component
 * redraws on animation frames only when the buffer changed, so the draw rate is
 * bounded by the display, not by the message rate. When `frozen`, drawing stops.
 */
export function LiveChart({ buffer, frozen }: { buffer: RollingChannelBuffer; frozen: boolean }) {
  const containerRef = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);

  // Create the plot once per buffer.
  useEffect(() => {
    const el = containerRef.current;
    if (!el) return;
    const { plot, destroy } = mountChart(
      makeOptions(el.clientWidth || 800, buffer.windowS),
      buffer.columns(PNEUMATIC_SERIES),
      el,
    );
    plotRef.current = plot;
    el.dataset.samples = String(buffer.total);
    return () => {
      destroy();
      plotRef.current = null;
    };
  }, [buffer]);

  // Redraw loop; stopped while frozen so the last picture stays put.
  useEffect(() => {
    const el = containerRef.current;
    let drawn = -1;
    let raf = 0;
    const draw = () => {
      const plot = plotRef.current;
      if (plot && el && buffer.version !== drawn) {
        drawn = buffer.version;
        plot.setData(buffer.columns(PNEUMATIC_SERIES));
        el.dataset.samples = String(buffer.total);
      }
    };
    const tick = () => {
      draw();
      raf = requestAnimationFrame(tick);
    };
    if (frozen) draw();
    else raf = requestAnimationFrame(tick);
    return () => cancelAnimationFrame(raf);
  }, [buffer, frozen]);

  return <div ref={containerRef} className="live-chart" data-testid="live-chart" data-samples="0" />;
}
