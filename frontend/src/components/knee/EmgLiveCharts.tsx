import { useEffect, useRef } from 'react';
import type uPlot from 'uplot';
import { rollingWindow } from '../../lib/rollingWindow';
import 'uplot/dist/uPlot.min.css';
import { muscleLabel, type LiveEmg } from '../../lib/emgLive';
import { chartOptions, mountChart } from '../../lib/uplotOptions';
import { StatusBadge } from '../StatusBadge';

const HEIGHT = 200;
// EMG charts redraw at most this often: three charts of 1250 points each at
// animation-frame rate would cost the page more than the signal shows.
const REDRAW_MS = 200;

function options(width: number, windowS: number): uPlot.Options {
  return chartOptions({
    width,
    height: HEIGHT,
    fontSize: 14,
    x: { label: 'time', unit: 's', size: 40, range: rollingWindow(windowS) },
    yAxes: [{ label: 'EMG', unit: 'mV' }],
    series: [
      { label: 'raw', unit: 'mV', color: '#7d8aa0', width: 1, spanGaps: true },
      { label: 'envelope', unit: 'mV', color: '#b3141b', width: 3, spanGaps: true },
    ],
  });
}

function EmgChannelChart({ emg, channel, frozen }: { emg: LiveEmg; channel: string; frozen: boolean }) {
  const ref = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);

  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const { plot, destroy } = mountChart(options(el.clientWidth || 600, emg.raw.windowS), emg.columns(channel), el);
    plotRef.current = plot;
    return () => {
      destroy();
      plotRef.current = null;
    };
  }, [emg, channel]);

  useEffect(() => {
    const el = ref.current;
    let drawn = -1;
    const draw = () => {
      if (plotRef.current && el && emg.version !== drawn) {
        drawn = emg.version;
        plotRef.current.setData(emg.columns(channel));
        el.dataset.samples = String(emg.total);
      }
    };
    draw();
    if (frozen) return;
    const timer = setInterval(draw, REDRAW_MS);
    return () => clearInterval(timer);
  }, [emg, channel, frozen]);

  return (
    <figure className="group-chart">
      <figcaption>
        {muscleLabel(channel)} <span className="mono muted">{channel}</span>
      </figcaption>
      <div ref={ref} className="group-plot" data-testid={`live-emg-${channel}`} data-samples="0" />
    </figure>
  );
}

/** Raw and envelope per channel, live, with the relay's gap and reject counters. */
export function EmgLiveCharts({ emg, channels, frozen }: { emg: LiveEmg; channels: string[]; frozen: boolean }) {
  const c = emg.counters;
  return (
    <div data-testid="live-emg">
      <p className="chart-note">
        Raw signal (grey, largest sample per 8 ms) and linear envelope (red: band-pass 20–450 Hz, 50 Hz notch, full-wave
        rectification, 6 Hz low-pass), computed on the server as the blocks arrive.{' '}
        <span data-testid="emg-counters">
          Blocks {c.frames} ·{' '}
          {c.gaps > 0 ? (
            <StatusBadge tone="warning" label={`${c.gaps} gaps (${c.missing_samples} samples missing)`} testId="emg-gaps" />
          ) : (
            <span data-testid="emg-gaps">no gaps</span>
          )}
          {c.rejected > 0 ? ` · ${c.rejected} bad blocks rejected` : ''}
        </span>
      </p>
      {channels.length === 0 ? (
        <p className="muted" data-testid="emg-waiting">
          Waiting for EMG…
        </p>
      ) : (
        channels.map((ch) => <EmgChannelChart key={ch} emg={emg} channel={ch} frozen={frozen} />)
      )}
    </div>
  );
}
