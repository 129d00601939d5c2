// The app's uPlot charts, built one way: size, axes in the app's font and text
// colour with the unit in the label, series from a palette, cursor and legend by
// name, the x axis in seconds unless told otherwise. What is particular to a chart
// (a rolling window, a log axis, a date axis, marker lines, a zoom handler) is an
// option, not a copy of the rest.

import uPlot from 'uplot';

/** Axis text and ticks: the page's text colour (`--c-text`). */
export const AXIS_STROKE = '#0b1220';
/** Series colours in order; the dash pattern tells lines apart too. */
export const SERIES_COLORS = ['#0b4fc4', '#d06a00', '#12733a', '#6b3fd4', '#b3141b', '#3b4657'];

/** `label [unit]`, or the label alone when there is no unit. */
export function withUnit(label: string, unit?: string): string {
  return unit ? `${label} [${unit}]` : label;
}

/** A colour token of the page (a CSS custom property), or `fallback` when unset or outside a browser. */
export function cssVar(name: string, fallback: string): string {
  if (typeof document === 'undefined') return fallback;
  const v = getComputedStyle(document.documentElement).getPropertyValue(name).trim();
  return v || fallback;
}

/** Legend value with `digits` decimals; '—' where there is none. */
export function fixedValue(digits: number) {
  return (_u: uPlot, v: number | null): string => (v == null ? '—' : v.toFixed(digits));
}

/** Legend value to `digits` significant digits; '—' where there is none. */
export function precisionValue(digits: number) {
  return (_u: uPlot, v: number | null): string => (v == null ? '—' : v.toPrecision(digits));
}

type LegendValue = (u: uPlot, v: number | null) => string;

export interface XAxisSpec {
  /** Axis title; none for a date axis, whose ticks say what they are. */
  label?: string;
  unit?: string;
  /** The x series' name in the legend when it is not the axis title. */
  legendLabel?: string;
  /** Height of the axis [CSS px] without its title; default 44. */
  size?: number;
  /** Dates (x in Unix seconds); default: plain numbers (seconds, rad/s…). */
  time?: boolean;
  /** Logarithmic (base 10), as a Bode plot's frequency axis. */
  log?: boolean;
  /** A fixed [min, max] (the scale then ignores the data) or uPlot's range callback. */
  range?: [number, number] | uPlot.Range.Function;
  /** Legend value of x. */
  value?: LegendValue;
}

export interface YAxisSpec {
  /** Scale key, which a series names in `axis`; default 'y' for the first axis, then 'y2', 'y3'… */
  key?: string;
  label: string;
  unit?: string;
  /** Default left; a right axis draws no grid (the left one's is enough). */
  side?: 'left' | 'right';
  /** Width of the axis [CSS px] without its title; default 64. */
  size?: number;
}

export interface SeriesSpec {
  label: string;
  /** Shown in brackets after the label in the legend. */
  unit?: string;
  /** Default: the palette's colour at the series' index. */
  color?: string;
  /** Line width [CSS px]; default 2. */
  width?: number;
  dash?: number[];
  /** Key of its y axis; default the first axis. */
  axis?: string;
  /** false: no points; a number: every point drawn, that size, filled; default uPlot's (points when sparse). */
  points?: false | number;
  /** Draw across gaps (null values). */
  spanGaps?: boolean;
  /** Legend value. */
  value?: LegendValue;
}

/** A labelled vertical line across the plot at `x` (an event, a band edge). */
export interface Marker {
  x: number;
  label: string;
  color: string;
  /** Line width [CSS px]; default 2. */
  width?: number;
  dash?: number[];
  /** Which side of the line the label is on; default right. */
  labelSide?: 'left' | 'right';
  /** Label top below the plot's top [CSS px]; default 2. */
  labelTop?: number;
}

export interface ChartOptionsSpec {
  width: number;
  height: number;
  /** Axis font size [px]; the titles are the same size, bold. Default 15. */
  fontSize?: number;
  /** Space for an axis title [CSS px]; default 24. */
  labelSize?: number;
  /** Default: time in seconds. */
  x?: XAxisSpec;
  yAxes: YAxisSpec[];
  series: SeriesSpec[];
  /** Colours for series without their own; default {@link SERIES_COLORS}. */
  palette?: readonly string[];
  /**
   * Dragging across the plot: 'none' (default; live data, where a zoom would
   * fight the rolling window), 'zoom' (uPlot zooms x, double-click resets) or
   * 'select' (a selection only, for a `setSelect` hook to act on).
   */
  drag?: 'none' | 'zoom' | 'select';
  /** The horizontal crosshair line; default shown. */
  crosshairY?: boolean;
  /** Further cursor settings (sync, event bindings). */
  cursor?: uPlot.Cursor;
  /** 'live' (values under the cursor), 'static' (default: names only) or 'hidden'. */
  legend?: 'live' | 'static' | 'hidden';
  /** Fills between two series (uPlot bands, series by index). */
  bands?: uPlot.Band[];
  /** Lines drawn across the plot, read on every redraw (so a ref's current value can change). */
  markers?: () => readonly Marker[];
  hooks?: uPlot.Hooks.Arrays;
  plugins?: uPlot.Plugin[];
}

const DEFAULT_X: XAxisSpec = { label: 'time', unit: 's' };
const DRAG: Record<NonNullable<ChartOptionsSpec['drag']>, uPlot.Cursor.Drag> = {
  none: { x: false, y: false },
  zoom: { x: true, y: false },
  select: { x: true, y: false, setScale: false },
};
const LEGEND: Record<NonNullable<ChartOptionsSpec['legend']>, uPlot.Legend> = {
  live: { live: true },
  static: { live: false },
  hidden: { show: false },
};

/** The uPlot options of one of the app's charts. Pure: no DOM. */
export function chartOptions(spec: ChartOptionsSpec): uPlot.Options {
  const fontSize = spec.fontSize ?? 15;
  const axisCommon = {
    font: `${fontSize}px system-ui, sans-serif`,
    labelFont: `700 ${fontSize}px system-ui, sans-serif`,
    stroke: AXIS_STROKE,
    labelSize: spec.labelSize ?? 24,
  };
  const x = spec.x ?? DEFAULT_X;
  const xLabel = x.label === undefined ? undefined : withUnit(x.label, x.unit);
  const keys = spec.yAxes.map((a, i) => a.key ?? (i === 0 ? 'y' : `y${i + 1}`));
  const palette = spec.palette ?? SERIES_COLORS;

  const scales: uPlot.Scales = {
    x: {
      time: x.time ?? false,
      ...(x.log ? { distr: 3 as const, log: 10 as const } : {}),
      ...(x.range ? { range: x.range } : {}),
      ...(Array.isArray(x.range) ? { auto: false } : {}),
    },
  };
  for (const k of keys) scales[k] = { auto: true };

  const xSeries: uPlot.Series = {};
  const legendLabel = x.legendLabel ?? xLabel;
  if (legendLabel !== undefined) xSeries.label = legendLabel;
  if (x.value) xSeries.value = x.value;

  const series: uPlot.Series[] = [
    xSeries,
    ...spec.series.map((s, i): uPlot.Series => {
      const color = s.color ?? palette[i % palette.length];
      return {
        label: withUnit(s.label, s.unit),
        scale: s.axis ?? keys[0],
        stroke: color,
        width: s.width ?? 2,
        ...(s.dash ? { dash: s.dash } : {}),
        ...(s.spanGaps ? { spanGaps: true } : {}),
        ...(s.points === false ? { points: { show: false } } : {}),
        ...(typeof s.points === 'number' ? { points: { show: true, size: s.points, fill: color } } : {}),
        ...(s.value ? { value: s.value } : {}),
      };
    }),
  ];

  const axes: uPlot.Axis[] = [
    { ...axisCommon, size: x.size ?? 44, ...(xLabel !== undefined ? { label: xLabel } : {}) },
    ...spec.yAxes.map(
      (a, i): uPlot.Axis => ({
        ...axisCommon,
        size: a.size ?? 64,
        scale: keys[i],
        label: withUnit(a.label, a.unit),
        ...(a.side === 'right' ? { side: 1 as const, grid: { show: false } } : {}),
      }),
    ),
  ];

  const plugins = [...(spec.plugins ?? []), ...(spec.markers ? [markersPlugin(spec.markers)] : [])];
  return {
    width: spec.width,
    height: spec.height,
    cursor: {
      ...(spec.crosshairY === false ? { y: false } : {}),
      drag: { ...DRAG[spec.drag ?? 'none'] },
      ...spec.cursor,
    },
    legend: { ...LEGEND[spec.legend ?? 'static'] },
    scales,
    series,
    axes,
    ...(spec.bands ? { bands: spec.bands } : {}),
    ...(spec.hooks ? { hooks: spec.hooks } : {}),
    ...(plugins.length ? { plugins } : {}),
  };
}

/** Draws {@link Marker}s inside the plot area; those outside the x range are left out. */
export function markersPlugin(markers: () => readonly Marker[]): uPlot.Plugin {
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
        for (const m of markers()) {
          if (m.x < xMin || m.x > xMax) continue;
          const x = Math.round(u.valToPos(m.x, 'x', true));
          const onLeft = m.labelSide === 'left';
          ctx.strokeStyle = m.color;
          ctx.fillStyle = m.color;
          ctx.lineWidth = (m.width ?? 2) * dpr;
          ctx.setLineDash((m.dash ?? []).map((d) => d * dpr));
          ctx.beginPath();
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + height);
          ctx.stroke();
          ctx.textAlign = onLeft ? 'right' : 'left';
          ctx.fillText(m.label, x + (onLeft ? -4 : 4) * dpr, top + (m.labelTop ?? 2) * dpr);
        }
        ctx.restore();
      },
    },
  };
}

/**
 * Draws a chart into `el` and keeps it as wide as `el` (its height stays).
 * `destroy` stops watching the size and removes the chart: an effect's clean-up.
 */
export function mountChart(
  opts: uPlot.Options,
  data: uPlot.AlignedData,
  el: HTMLElement,
): { plot: uPlot; destroy: () => void } {
  const plot = new uPlot(opts, data, el);
  const ro = new ResizeObserver(() => {
    const w = el.clientWidth;
    if (w > 0 && w !== plot.width) plot.setSize({ width: w, height: plot.height });
  });
  ro.observe(el);
  return {
    plot,
    destroy: () => {
      ro.disconnect();
      plot.destroy();
    },
  };
}
