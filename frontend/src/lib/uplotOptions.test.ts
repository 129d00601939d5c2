import { afterEach, describe, expect, it } from 'vitest';
import uPlot from 'uplot';
import { rollingWindow } from './rollingWindow';
import {
  AXIS_STROKE,
  SERIES_COLORS,
  chartOptions,
  cssVar,
  fixedValue,
  markersPlugin,
  precisionValue,
  withUnit,
} from './uplotOptions';

const u = {} as uPlot;

describe('withUnit', () => {
  it('puts the unit in brackets, and leaves a dimensionless label alone', () => {
    expect(withUnit('force', 'N')).toBe('force [N]');
    expect(withUnit('α', '')).toBe('α');
    expect(withUnit('α')).toBe('α');
  });
});

describe('chartOptions', () => {
  const base = chartOptions({
    width: 640,
    height: 250,
    yAxes: [{ label: 'position', unit: 'mm' }],
    series: [{ label: 'x', unit: 'mm' }, { label: 'x_d', unit: 'mm', dash: [12, 6] }],
  });

  it('takes the size, and defaults to time in seconds on x, static legend, no drag', () => {
    expect(base.width).toBe(640);
    expect(base.height).toBe(250);
    expect(base.scales?.x).toEqual({ time: false });
    expect(base.series[0]).toEqual({ label: 'time [s]' });
    expect(base.axes?.[0]).toMatchObject({ label: 'time [s]', size: 44 });
    expect(base.legend).toEqual({ live: false });
    expect(base.cursor).toEqual({ drag: { x: false, y: false } });
    expect(base.bands).toBeUndefined();
    expect(base.plugins).toBeUndefined();
  });

  it("draws the axes in the app's font and text colour, units in the labels", () => {
    const y = base.axes?.[1];
    expect(y).toEqual({
      font: '15px system-ui, sans-serif',
      labelFont: '700 15px system-ui, sans-serif',
      stroke: AXIS_STROKE,
      labelSize: 24,
      size: 64,
      scale: 'y',
      label: 'position [mm]',
    });
    const big = chartOptions({ width: 1, height: 1, fontSize: 16, labelSize: 28, yAxes: [{ label: 'a' }], series: [] });
    expect(big.axes?.[0]).toMatchObject({ font: '16px system-ui, sans-serif', labelFont: '700 16px system-ui, sans-serif', labelSize: 28 });
  });

  it('colours series from the palette in order, on the first axis, 2 px wide unless told', () => {
    expect(base.series[1]).toEqual({ label: 'x [mm]', scale: 'y', stroke: SERIES_COLORS[0], width: 2 });
    expect(base.series[2]).toEqual({ label: 'x_d [mm]', scale: 'y', stroke: SERIES_COLORS[1], width: 2, dash: [12, 6] });
    const own = chartOptions({
      width: 1,
      height: 1,
      yAxes: [{ label: 'a' }],
      series: [{ label: 'p' }, { label: 'q', color: '#123456', width: 3 }, { label: 'r' }],
      palette: ['#aaaaaa', '#bbbbbb'],
    });
    expect(own.series.slice(1).map((s) => [s.stroke, s.width])).toEqual([
      ['#aaaaaa', 2],
      ['#123456', 3],
      ['#aaaaaa', 2],
    ]);
  });

  it('puts a second axis on the right with its own scale and no grid', () => {
    const o = chartOptions({
      width: 1,
      height: 1,
      yAxes: [
        { key: 'mm', label: 'position', unit: 'mm' },
        { key: 'N', label: 'force', unit: 'N', side: 'right' },
      ],
      series: [{ label: 'x', unit: 'mm' }, { label: 'force', unit: 'N', axis: 'N' }],
    });
    expect(o.scales).toEqual({ x: { time: false }, mm: { auto: true }, N: { auto: true } });
    expect(o.axes?.[1]).toMatchObject({ scale: 'mm', label: 'position [mm]' });
    expect(o.axes?.[1]?.side).toBeUndefined();
    expect(o.axes?.[2]).toMatchObject({ scale: 'N', label: 'force [N]', side: 1, grid: { show: false } });
    expect(o.series.map((s) => s.scale)).toEqual([undefined, 'mm', 'N']);
    // Keys by default: y, y2.
    const d = chartOptions({ width: 1, height: 1, yAxes: [{ label: 'a' }, { label: 'b', side: 'right' }], series: [] });
    expect(Object.keys(d.scales ?? {})).toEqual(['x', 'y', 'y2']);
  });

  it('a live chart: the rolling window on x', () => {
    const range = rollingWindow(10);
    const o = chartOptions({ width: 1, height: 1, x: { label: 'time', unit: 's', range }, yAxes: [{ label: 'a' }], series: [] });
    expect(o.scales?.x).toEqual({ time: false, range });
  });

  it("the frequency chart: a log x axis with its own legend name and values, live legend", () => {
    const o = chartOptions({
      width: 1,
      height: 1,
      x: { label: 'frequency ω', unit: 'rad/s', legendLabel: 'ω [rad/s]', size: 48, log: true, value: precisionValue(3) },
      yAxes: [{ label: '|Y| [dB]', size: 72 }],
      series: [{ label: 'unassisted', color: '#000000', value: precisionValue(4) }],
      legend: 'live',
    });
    expect(o.scales?.x).toEqual({ time: false, distr: 3, log: 10 });
    expect(o.axes?.[0]).toMatchObject({ label: 'frequency ω [rad/s]', size: 48 });
    expect(o.series[0]?.label).toBe('ω [rad/s]');
    const fmt = o.series[1]?.value as (u: uPlot, v: number | null) => string;
    expect(fmt(u, 12.3456)).toBe('12.35');
    expect(fmt(u, null)).toBe('—');
    expect(o.legend).toEqual({ live: true });
  });

  it('the progress chart: dates on x with a fixed range, untitled; filled points; hidden legend', () => {
    const o = chartOptions({
      width: 1,
      height: 1,
      x: { time: true, range: [100, 200], size: 60 },
      yAxes: [{ label: 'N·m/rad', size: 72 }],
      series: [{ label: 'K', unit: 'N·m/rad', spanGaps: true, points: 9 }],
      crosshairY: false,
      legend: 'hidden',
    });
    expect(o.scales?.x).toEqual({ time: true, range: [100, 200], auto: false });
    expect(o.series[0]).toEqual({});
    expect(o.axes?.[0]?.label).toBeUndefined();
    expect(o.series[1]).toMatchObject({
      label: 'K [N·m/rad]',
      spanGaps: true,
      points: { show: true, size: 9, fill: SERIES_COLORS[0] },
    });
    expect(o.cursor).toEqual({ y: false, drag: { x: false, y: false } });
    expect(o.legend).toEqual({ show: false });
  });

  it('the review chart: a selection drag with its hook, cursor extras, a band and the event markers', () => {
    const setSelect = [() => {}];
    const sync = { key: 'review', setSeries: false };
    const o = chartOptions({
      width: 1,
      height: 1,
      x: { label: 'time', unit: 's', value: fixedValue(3) },
      yAxes: [{ label: 'mm', size: 72 }],
      series: [{ label: 'mean', unit: 'mm', color: '#0b4fc4' }, { label: 'min' }, { label: 'max' }],
      bands: [{ series: [3, 2], fill: '#0b4fc422' }],
      crosshairY: false,
      drag: 'select',
      cursor: { sync },
      legend: 'live',
      hooks: { setSelect },
      markers: () => [{ x: 1, label: 'start', color: '#12733a' }],
    });
    expect(o.cursor).toEqual({ y: false, drag: { x: true, y: false, setScale: false }, sync });
    expect(o.hooks?.setSelect).toBe(setSelect);
    expect(o.bands).toEqual([{ series: [3, 2], fill: '#0b4fc422' }]);
    expect(o.plugins).toHaveLength(1);
    expect((o.series[0]?.value as (u: uPlot, v: number | null) => string)(u, 1.23456)).toBe('1.235');
    expect(o.series[1]?.label).toBe('mean [mm]');
  });

  it('zoom drag and points off, as the identification traces have them', () => {
    const o = chartOptions({ width: 1, height: 1, yAxes: [{ label: 'a' }], series: [{ label: 'p', points: false }], drag: 'zoom' });
    expect(o.cursor?.drag).toEqual({ x: true, y: false });
    expect(o.series[1]?.points).toEqual({ show: false });
  });
});

describe('markersPlugin', () => {
  /** A stand-in plot recording what is drawn on its canvas. */
  function fakePlot(xMin: number, xMax: number) {
    const calls: string[] = [];
    const ctx = new Proxy({} as Record<string, unknown>, {
      get: (target, key: string) =>
        key in target ? target[key] : (...args: unknown[]) => calls.push(`${key}(${args.join(',')})`),
      set: (target, key: string, v) => {
        target[key] = v;
        calls.push(`${key}=${String(v)}`);
        return true;
      },
    });
    const plot = {
      ctx,
      bbox: { left: 10, top: 20, width: 100, height: 50 },
      scales: { x: { min: xMin, max: xMax } },
      valToPos: (v: number) => 10 + v * 10,
    } as unknown as uPlot;
    return { plot, calls };
  }

  const pxRatio = uPlot.pxRatio; // unset outside a browser
  afterEach(() => {
    uPlot.pxRatio = pxRatio;
  });

  it('draws a labelled line per marker inside the x range, left or right of the line, in device pixels', () => {
    uPlot.pxRatio = 2;
    const { plot, calls } = fakePlot(0, 10);
    const draw = markersPlugin(() => [
      { x: 2, label: 'start', color: '#12733a' },
      { x: 5, label: 'edge', color: '#3b4657', width: 1.5, dash: [6, 4], labelSide: 'left', labelTop: 20 },
      { x: 11, label: 'outside', color: '#d01920' },
    ]).hooks.draw as (u: uPlot) => void;
    draw(plot);
    const texts = calls.filter((c) => c.startsWith('fillText'));
    // Lines at 30 and 60 (device px); labels 4 CSS px beside them, labelTop (default 2) below the top.
    expect(texts).toEqual(['fillText(start,38,24)', 'fillText(edge,52,60)']);
    expect(calls).toContain('font=24px system-ui, sans-serif');
    expect(calls).toContain('textAlign=right');
    expect(calls).toContain('setLineDash(12,8)');
    expect(calls).toContain('lineWidth=3');
    expect(calls.filter((c) => c === 'stroke()')).toHaveLength(2);
  });
});

describe('cssVar', () => {
  it('falls back outside a browser', () => {
    expect(cssVar('--c-series-x', '#0b4fc4')).toBe('#0b4fc4');
  });
});
