import { useEffect, useRef } from 'react';
import uPlot from 'uplot';
import { rollingWindow } from '../lib/rollingWindow';
import 'uplot/dist/uPlot.min.css';
import type { RollingSampleBuffer } from '../lib/sampleBuffer';

const HEIGHT = 400;
const AXIS_FONT = '16px system-ui, sans-serif';
const LABEL_FONT = '700 16px system-ui, sans-serif';

function cssVar(name: string, fallback: string): string {
  const v = getComputedStyle(document.documentElement).getPropertyValue(name).trim();
  return v || fallback;
}

function makeOptions(width: number, windowS: number): uPlot.Options {
  const axisCommon = { font: AXIS_FONT, labelFont: LABEL_FONT, stroke: '#0b1220', size: 64, labelSize: 28 };
  return {
    width,
    height: HEIGHT,
    // Live data: no zoom-by-drag, which would fight the rolling window.
    cursor: { drag: { x: false, y: false } },
    legend: { live: false },
    scales: {
      x: {
        time: false,
        // A fixed-width window: fills from the left, then scrolls with the newest sample.
        range: rollingWindow(windowS),
      },
      mm: { auto: true },
      N: { auto: true },
    },
    series: [
      { label: 'time [s]' },
      { label: 'x_d desired [mm]', scale: 'mm', stroke: cssVar('--c-series-xd', '#6b3fd4'), width: 2, dash: [12, 6] },
      { label: 'x_c commanded [mm]', scale: 'mm', stroke: cssVar('--c-series-xc', '#d06a00'), width: 2, dash: [3, 5] },
      { label: 'x measured [mm]', scale: 'mm', stroke: cssVar('--c-series-x', '#0b4fc4'), width: 3 },
      { label: 'force [N]', scale: 'N', stroke: cssVar('--c-series-f', '#12733a'), width: 2, dash: [16, 4, 3, 4] },
    ],
    axes: [
      { ...axisCommon, label: 'time [s]', size: 48 },
      { ...axisCommon, scale: 'mm', label: 'position [mm]' },
      { ...axisCommon, scale: 'N', side: 1, label: 'force [N]', grid: { show: false } },
    ],
  };
}

/**
 * Rolling telemetry chart. The owner pushes samples into `buffer`; this component
 * redraws on animation frames only when the buffer changed, so the draw rate is
 * bounded by the display, not by the message rate. When `frozen`, drawing stops.
 */
export function LiveChart({ buffer, frozen }: { buffer: RollingSampleBuffer; frozen: boolean }) {
  const containerRef = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);

  // Create the plot once per buffer.
  useEffect(() => {
    const el = containerRef.current;
    if (!el) return;
    const plot = new uPlot(makeOptions(el.clientWidth || 800, buffer.windowS), buffer.columns(), el);
    plotRef.current = plot;
    el.dataset.samples = String(buffer.total);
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
        plot.setData(buffer.columns());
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
