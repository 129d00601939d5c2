// Display units for recorded channels: positions in mm, pressures in bar, forces in N.

export interface DisplayUnit {
  unit: string;
  /** display value = wire value × factor */
  factor: number;
  /** decimals shown in summaries */
  digits: number;
}

const CONVERSIONS: Record<string, DisplayUnit> = {
  m: { unit: 'mm', factor: 1000, digits: 2 },
  mm: { unit: 'mm', factor: 1, digits: 2 },
  Pa: { unit: 'bar', factor: 1e-5, digits: 3 },
  kPa: { unit: 'bar', factor: 1e-2, digits: 3 },
  MPa: { unit: 'bar', factor: 10, digits: 3 },
  bar: { unit: 'bar', factor: 1, digits: 3 },
  N: { unit: 'N', factor: 1, digits: 1 },
  'm/s': { unit: 'mm/s', factor: 1000, digits: 1 },
  s: { unit: 's', factor: 1, digits: 3 },
  rad: { unit: '°', factor: 180 / Math.PI, digits: 2 },
  deg: { unit: '°', factor: 1, digits: 2 },
  'rad/s': { unit: '°/s', factor: 180 / Math.PI, digits: 1 },
  'N*m': { unit: 'N·m', factor: 1, digits: 2 },
  Nm: { unit: 'N·m', factor: 1, digits: 2 },
};

export function displayUnit(wireUnit: string): DisplayUnit {
  return CONVERSIONS[wireUnit.trim()] ?? { unit: wireUnit.trim(), factor: 1, digits: 3 };
}

/** Convert one value; null / NaN / non-numbers stay null (a gap in a chart). */
export function toDisplay(value: number | null | undefined, du: DisplayUnit): number | null {
  return typeof value === 'number' && Number.isFinite(value) ? value * du.factor : null;
}

export function formatDisplay(value: number | null | undefined, du: DisplayUnit): string {
  const v = toDisplay(value, du);
  if (v === null) return '—';
  const text = v.toFixed(du.digits);
  // -0.0001 shown to one decimal is "-0.0": drop the sign of a zero.
  return /^-0(\.0*)?$/.test(text) ? text.slice(1) : text;
}

const KNOWN_NAMES: Record<string, string> = {
  x_m: 'x measured position',
  x_c_m: 'x_c commanded position',
  x_d_m: 'x_d desired position',
  force_N: 'interaction force',
  u_c_N: 'u_c commanded actuator force',
  u_applied_N: 'u applied actuator force',
  v_m_per_s: 'v velocity',
  p1_Pa: 'p1 chamber pressure',
  p2_Pa: 'p2 chamber pressure',
};

/** Readable name of a channel: known ones spelled out, others without their unit suffix. */
export function channelLabel(name: string): string {
  const known = KNOWN_NAMES[name];
  if (known) return known;
  const stripped = name.replace(/_(m_per_s|rad_per_s|N_per_m|m|mm|N|Nm|Pa|kPa|bar|s|rad|deg|V|A)$/, '');
  return stripped || name;
}

/**
 * Order for the review page: positions, forces, pressures, then anything else;
 * within a group, the order the server listed them.
 */
export function sortChannels(names: readonly string[], units: Record<string, string>): string[] {
  const order = ['mm', '°', 'mm/s', '°/s', 'N', 'N·m', 'bar'];
  const rank = (n: string) => {
    const i = order.indexOf(displayUnit(units[n] ?? '').unit);
    return i < 0 ? order.length : i;
  };
  return names
    .map((n, i) => ({ n, i }))
    .sort((a, b) => rank(a.n) - rank(b.n) || a.i - b.i)
    .map(({ n }) => n);
}
