import { useEffect, useRef } from 'react';
import type uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import { chartOptions, mountChart, precisionValue, type Marker } from '../../lib/uplotOptions';

const HEIGHT = 280;

export interface FrequencySeries {
  label: string;
  values: (number | null)[];
  color: string;
  width?: number;
  dash?: number[];
}

/**
 * Vertical lines at the band edges, labelled. Neighbouring edges can be close (the
 * normal band is narrow): the first label left of its line, the next right of its
 * own, on alternate rows.
 */
function edgeMarkers(edges: { w: number; label: string }[]): Marker[] {
  return edges.map((e, i): Marker => ({
    x: e.w,
    label: e.label,
    color: '#3b4657',
    width: 1.5,
    dash: [6, 4],
    labelSide: i % 2 === 0 ? 'left' : 'right',
    labelTop: 4 + 16 * (i % 2),
  }));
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
    const { plot, destroy } = mountChart(
      chartOptions({
        width: el.clientWidth || 800,
        height: HEIGHT,
        labelSize: 26,
        x: {
          label: 'frequency ω',
          unit: 'rad/s',
          legendLabel: 'ω [rad/s]',
          size: 48,
          log: true,
          value: precisionValue(3),
        },
        yAxes: [{ label: yLabel, size: 72 }],
        series: series.map((s) => ({
          label: s.label,
          color: s.color,
          width: s.width,
          dash: s.dash,
          value: precisionValue(4),
        })),
        legend: 'live',
        markers: () => edgeMarkers(edgesRef.current),
      }),
      [w, ...series.map((s) => s.values)],
      el,
    );
    plotRef.current = plot;
    return () => {
      destroy();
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
