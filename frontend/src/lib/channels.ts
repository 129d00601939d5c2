// Live telemetry channels: what a channel is (from its name's unit suffix), how it
// is shown, and which charts a device kind gets. Pure: no DOM, no React.

import type { DeviceKind } from '../api/types';

/** A kind of quantity; channels of one group share a chart and an axis. */
export type ChannelGroup =
  | 'position'
  | 'angle'
  | 'velocity'
  | 'angular_velocity'
  | 'force'
  | 'torque'
  | 'gain'
  | 'frequency'
  | 'pressure'
  | 'other';

export interface ChannelInfo {
  group: ChannelGroup;
  /** Display unit ('' for dimensionless). */
  unit: string;
  /** display value = wire value × factor */
  factor: number;
}

const DEG_PER_RAD = 180 / Math.PI;

/** Group titles and their order on the page. */
export const GROUP_TITLES: Record<ChannelGroup, string> = {
  angle: 'Joint angles',
  position: 'Positions',
  torque: 'Torques',
  force: 'Forces',
  velocity: 'Velocities',
  angular_velocity: 'Angular velocities',
  gain: 'Gains',
  frequency: 'Frequency',
  pressure: 'Pressures',
  other: 'Other',
};
const GROUP_ORDER = Object.keys(GROUP_TITLES) as ChannelGroup[];

/** Dimensionless controller gains by name (seed 000's alpha; beta_s carries seconds but is a gain). */
const GAINS: Record<string, ChannelInfo> = {
  alpha: { group: 'gain', unit: '', factor: 1 },
  beta: { group: 'gain', unit: 's', factor: 1 },
  beta_s: { group: 'gain', unit: 's', factor: 1 },
};

/**
 * What a channel is, from its name: the unit suffix decides (`_N_m`/`_Nm` torque
 * before `_m` position, `_rad_s` before `_rad`). A rate named like a frequency
 * (`omega...`, `freq...`) stays in rad/s; other angular rates are shown in °/s.
 *
 * @example channelInfo('knee_angle_rad') // { group: 'angle', unit: '°', factor: 57.29… }
 */
export function channelInfo(name: string): ChannelInfo {
  const gain = GAINS[name];
  if (gain) return gain;
  if (/(_N_m|_Nm)$/.test(name)) return { group: 'torque', unit: 'N·m', factor: 1 };
  if (/_rad_s$|_rad_per_s$/.test(name)) {
    return /^(omega|w_|freq)/.test(name)
      ? { group: 'frequency', unit: 'rad/s', factor: 1 }
      : { group: 'angular_velocity', unit: '°/s', factor: DEG_PER_RAD };
  }
  if (/_Hz$/.test(name)) return { group: 'frequency', unit: 'Hz', factor: 1 };
  if (/_rad$/.test(name)) return { group: 'angle', unit: '°', factor: DEG_PER_RAD };
  if (/_deg$/.test(name)) return { group: 'angle', unit: '°', factor: 1 };
  if (/_m_per_s$|_m_s$/.test(name)) return { group: 'velocity', unit: 'mm/s', factor: 1000 };
  if (/_m$/.test(name)) return { group: 'position', unit: 'mm', factor: 1000 };
  if (/_N$/.test(name)) return { group: 'force', unit: 'N', factor: 1 };
  if (/_Pa$/.test(name)) return { group: 'pressure', unit: 'bar', factor: 1e-5 };
  return { group: 'other', unit: '', factor: 1 };
}

/** Convert a wire value for display; non-finite values are a gap (null). */
export function toDisplayValue(value: number | undefined, info: ChannelInfo): number | null {
  return value !== undefined && Number.isFinite(value) ? value * info.factor : null;
}

const KNOWN_LABELS: Record<string, string> = {
  knee_angle_rad: 'knee angle',
  knee_reference_rad: 'knee reference',
  muscle_torque_N_m: 'muscle torque',
  sea_torque_N_m: 'SEA torque',
  motor_torque_N_m: 'motor torque',
  alpha: 'α',
  beta_s: 'β',
  omega_hat_rad_s: 'estimated frequency ω̂',
};

/** Readable label: known channels spelled out, others without their unit suffix, underscores as spaces. */
export function liveLabel(name: string): string {
  const known = KNOWN_LABELS[name];
  if (known) return known;
  const stripped = name.replace(/_(N_m|Nm|rad_s|rad_per_s|m_per_s|m_s|rad|deg|Hz|m|N|Pa|s)$/, '');
  return (stripped || name).replace(/_/g, ' ');
}

/** One line of a chart. */
export interface SeriesSpec {
  channel: string;
  label: string;
  /** 'y' (left axis) or 'y2' (right axis). */
  scale: 'y' | 'y2';
  dash?: number[];
}

export interface AxisSpec {
  label: string;
  unit: string;
}

/** One live chart: its series, left and optional right axis. */
export interface ChartSpec {
  id: string;
  title: string;
  series: SeriesSpec[];
  left: AxisSpec;
  right?: AxisSpec;
}

const DASHES: (number[] | undefined)[] = [undefined, [12, 6], [3, 5], [16, 4, 3, 4], [8, 3, 2, 3]];

function axisLabel(title: string, unit: string): string {
  return unit ? `${title} [${unit}]` : title;
}

/**
 * The fallback: one chart per group of the channels present (in page order),
 * one axis per chart; lines told apart by dash as well as colour.
 */
export function groupCharts(channels: readonly string[]): ChartSpec[] {
  const by = new Map<ChannelGroup, string[]>();
  for (const c of channels) {
    if (c === 't_s') continue;
    const g = channelInfo(c).group;
    by.set(g, [...(by.get(g) ?? []), c]);
  }
  const out: ChartSpec[] = [];
  for (const g of GROUP_ORDER) {
    const names = by.get(g);
    if (!names) continue;
    const unit = channelInfo(names[0]!).unit;
    // Units can differ inside 'gain' and 'other': a second axis for the second unit.
    const units = [...new Set(names.map((n) => channelInfo(n).unit))];
    const right = units.length > 1 ? units[1]! : undefined;
    out.push({
      id: g,
      title: GROUP_TITLES[g],
      series: names.map((n, i) => ({
        channel: n,
        label: liveLabel(n),
        scale: right !== undefined && channelInfo(n).unit === right ? 'y2' : 'y',
        dash: DASHES[i % DASHES.length],
      })),
      left: { label: axisLabel(GROUP_TITLES[g], unit), unit },
      ...(right !== undefined ? { right: { label: axisLabel(GROUP_TITLES[g], right), unit: right } } : {}),
    });
  }
  return out;
}

/** The knee exoskeleton's charts (seed 000): angle vs reference, torques, gains, frequency. */
const KNEE_CHARTS: ChartSpec[] = [
  {
    id: 'knee',
    title: 'Knee angle',
    series: [
      { channel: 'knee_angle_rad', label: 'knee angle', scale: 'y' },
      { channel: 'knee_reference_rad', label: 'reference', scale: 'y', dash: [12, 6] },
    ],
    left: { label: 'knee angle [°]', unit: '°' },
  },
  {
    id: 'torque',
    title: 'Torques',
    series: [
      { channel: 'muscle_torque_N_m', label: 'muscle', scale: 'y' },
      { channel: 'sea_torque_N_m', label: 'SEA (at the knee)', scale: 'y', dash: [12, 6] },
      { channel: 'motor_torque_N_m', label: 'motor (right axis)', scale: 'y2', dash: [3, 5] },
    ],
    left: { label: 'knee torque [N·m]', unit: 'N·m' },
    // The stepper's torque is two orders smaller than the knee's: its own axis.
    right: { label: 'motor torque [N·m]', unit: 'N·m' },
  },
  {
    id: 'gains',
    title: 'Gains',
    series: [
      { channel: 'alpha', label: 'α', scale: 'y' },
      { channel: 'beta_s', label: 'β (right axis)', scale: 'y2', dash: [12, 6] },
    ],
    left: { label: 'α', unit: '' },
    right: { label: 'β [s]', unit: 's' },
  },
  {
    id: 'frequency',
    title: 'Estimated movement frequency',
    series: [{ channel: 'omega_hat_rad_s', label: 'ω̂', scale: 'y' }],
    left: { label: 'ω̂ [rad/s]', unit: 'rad/s' },
  },
];

/** The cable robot's charts (seed 001): per joint its angle and torques, the four tensions, the opposition. */
const CABLE_CHARTS: ChartSpec[] = (['hip', 'knee'] as const).flatMap((joint): ChartSpec[] => [
  {
    id: `${joint}-angle`,
    title: `${joint === 'hip' ? 'Hip' : 'Knee'} angle`,
    series: [
      { channel: `theta_${joint}_rad`, label: `${joint} angle`, scale: 'y' },
      { channel: `theta_d_${joint}_rad`, label: 'desired', scale: 'y', dash: [12, 6] },
    ],
    left: { label: `${joint} angle [°]`, unit: '°' },
  },
  {
    id: `${joint}-torque`,
    title: `${joint === 'hip' ? 'Hip' : 'Knee'} torques`,
    series: [
      { channel: `tau_patient_${joint}_Nm`, label: 'patient (estimated)', scale: 'y' },
      { channel: `tau_cable_${joint}_Nm`, label: 'cables', scale: 'y', dash: [12, 6] },
      { channel: `tau_d_${joint}_Nm`, label: 'commanded', scale: 'y', dash: [3, 5] },
    ],
    left: { label: `${joint} torque [N·m]`, unit: 'N·m' },
  },
]).concat([
  {
    id: 'forces',
    title: 'Cable tensions',
    series: [1, 2, 3, 4].map((i) => ({ channel: `f${i}_N`, label: `cable ${i}`, scale: 'y' as const, dash: DASHES[i - 1] })),
    left: { label: 'tension [N]', unit: 'N' },
  },
  {
    id: 'opposition',
    title: 'Opposition share',
    // The torque vector (tau_p . tau_cable < 0, the headline) and each joint's sign reading.
    series: [
      { channel: 'opposition_share', label: 'torque vector (τp·τcable < 0)', scale: 'y' },
      { channel: 'opposition_share_hip', label: 'hip', scale: 'y', dash: [12, 6] },
      { channel: 'opposition_share_knee', label: 'knee', scale: 'y', dash: [3, 5] },
    ],
    left: { label: 'opposition share', unit: '' },
  },
]);

/** Device kinds with a layout of their own. */
const KIND_CHARTS: Partial<Record<string, ChartSpec[]>> = { knee_exo: KNEE_CHARTS, cable: CABLE_CHARTS };

/**
 * Charts for a device kind given the channels the stream sends. The knee
 * exoskeleton and the cable robot get their own layouts (series whose channel
 * is not sent are left out, and channels a layout does not name get generic
 * charts after it); any other kind gets {@link groupCharts}. The pneumatic rig
 * keeps its own chart component and does not come here.
 */
export function chartsFor(kind: DeviceKind | string, channels: readonly string[]): ChartSpec[] {
  const layout = KIND_CHARTS[kind];
  if (!layout) return groupCharts(channels);
  const present = new Set(channels);
  const used = new Set<string>();
  const out: ChartSpec[] = [];
  for (const spec of layout) {
    const series = spec.series.filter((s) => present.has(s.channel));
    if (series.length === 0) continue;
    series.forEach((s) => used.add(s.channel));
    out.push({ ...spec, series, ...(series.some((s) => s.scale === 'y2') ? {} : { right: undefined }) });
  }
  const rest = channels.filter((c) => c !== 't_s' && !used.has(c));
  return [...out, ...groupCharts(rest).map((c) => ({ ...c, id: `more-${c.id}` }))];
}

/** The frequency band (index) that contains `w`, or -1; a band's upper edge belongs to the next band. */
export function bandIndex(bands: readonly { w_lo_rad_s: number; w_hi_rad_s: number }[], w: number | null): number {
  if (w === null || !Number.isFinite(w)) return -1;
  for (let i = 0; i < bands.length; i++) {
    const b = bands[i]!;
    const last = i === bands.length - 1;
    if (w >= b.w_lo_rad_s && (w < b.w_hi_rad_s || (last && w <= b.w_hi_rad_s))) return i;
  }
  return -1;
}
