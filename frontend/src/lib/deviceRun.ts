// Pure helpers of the identification run on the pneumatic rig (seed 003 over Zenoh):
// Table 1's configurations and their angles, the rigs that offer it, the form's
// checks, the step list's state from the run's progress, the server's messages.
import { ApiError, errorMessage } from '../api/client';
import type { DeviceQuality, DeviceRunRequest, Identification, RunProgress } from '../api/identification';
import type { Device } from '../api/types';
import { sig } from './identification';

export type TableConfiguration = '1' | '2' | '3' | '4';

/** Table 1: the four walking configurations, (thigh θ1, knee θ2, ankle θ3) [deg]. */
export const TABLE1: Record<TableConfiguration, readonly [number, number, number]> = {
  '1': [110, 5, -100],
  '2': [90, 50, -90],
  '3': [100, 5, -110],
  '4': [75, 10, -82],
};
export const TABLE1_LABELS: readonly TableConfiguration[] = ['1', '2', '3', '4'];

/** The server's bounds and defaults of a device run. */
export const DEVICE_MIN_DURATION_S = 5;
export const DEVICE_MAX_DURATION_S = 60;
export const DEVICE_DEFAULT_DURATION_S = 20;
export const FORCE_GAIN_MIN = 0;
export const FORCE_GAIN_MAX = 50;
export const FORCE_GAIN_DEFAULT = 10;

/** An angle in degrees with a true minus sign: "−90°", "5°", "82.5°". */
export function formatAngle(deg: number): string {
  if (!Number.isFinite(deg)) return '—';
  const rounded = Math.round(deg * 10) / 10;
  const text = Number.isInteger(rounded) ? Math.abs(rounded).toFixed(0) : Math.abs(rounded).toFixed(1);
  return `${rounded < 0 ? '\u2212' : ''}${text}°`;
}

/** "θ1 = 90°, θ2 = 50°, θ3 = −90°". */
export function anglesText(angles: readonly number[]): string {
  return angles.map((a, i) => `θ${i + 1} = ${formatAngle(a)}`).join(', ');
}

/** The instruction for the therapist: "Set the leg to θ1 = 90°, θ2 = 50°, θ3 = −90°". */
export function setLegText(angles: readonly number[]): string {
  return `Set the leg to ${anglesText(angles)}`;
}

/** A configuration's angles [deg]: Table 1's, or those of a `custom:th1,th2,th3` label; null when unknown. */
export function anglesOf(label: string): number[] | null {
  if (label in TABLE1) return [...TABLE1[label as TableConfiguration]];
  const m = /^custom:\s*(-?[\d.]+)\s*,\s*(-?[\d.]+)\s*,\s*(-?[\d.]+)\s*$/.exec(label);
  if (!m) return null;
  const values = [m[1], m[2], m[3]].map(Number);
  return values.every(Number.isFinite) ? values : null;
}

/** "configuration 2", or "the custom configuration" for a custom label. */
export function configurationName(label: string): string {
  return label.startsWith('custom:') ? 'the custom configuration' : `configuration ${label}`;
}

/** Whether a device is a pneumatic rig that offers the identification set-up. */
export function offersIdentification(d: Pick<Device, 'kind' | 'info'>): boolean {
  if (d.kind !== 'pneumatic') return false;
  const config = (d.info as { config?: { setup?: unknown } } | undefined)?.config;
  return Array.isArray(config?.setup) && config.setup.includes('identification');
}

/** Online pneumatic rigs that can identify, idle ones first, then by id. */
export function identificationRigs<D extends Pick<Device, 'id' | 'kind' | 'online' | 'busy_session_id' | 'info'>>(
  devices: readonly D[],
): D[] {
  return devices
    .filter((d) => d.online && offersIdentification(d))
    .sort((a, b) => Number(!!a.busy_session_id) - Number(!!b.busy_session_id) || a.id.localeCompare(b.id));
}

/** Whether the rig says it is a simulator (it then sets the configuration itself). */
export function isSimulatedRig(d: Pick<Device, 'info'> | null | undefined): boolean {
  return (d?.info as { simulated?: unknown } | undefined)?.simulated === true;
}

/** The rig select's option: "rig-1 (simulated, busy)". */
export function rigOptionLabel(d: Pick<Device, 'id' | 'busy_session_id' | 'info'>): string {
  const notes = [isSimulatedRig(d) ? 'simulated' : null, d.busy_session_id ? 'busy' : null].filter(Boolean);
  return notes.length ? `${d.id} (${notes.join(', ')})` : d.id;
}

/** Move `list[index]` by `delta` places (clamped); a new array. */
export function moveItem<T>(list: readonly T[], index: number, delta: number): T[] {
  const out = [...list];
  const to = Math.max(0, Math.min(out.length - 1, index + delta));
  if (index < 0 || index >= out.length || to === index) return out;
  const [item] = out.splice(index, 1);
  out.splice(to, 0, item as T);
  return out;
}

export interface DeviceRunForm {
  deviceId: string;
  /** The four configurations in run order. */
  order: readonly string[];
  /** Those to run. */
  checked: ReadonlySet<string>;
  duration: string;
  gain: string;
}

export type DeviceRunFormErrors = Partial<Record<'device' | 'configurations' | 'duration' | 'gain', string>>;

export type DeviceRunParsed = { ok: true; value: DeviceRunRequest } | { ok: false; errors: DeviceRunFormErrors };

function parseNumber(text: string): number | null {
  const t = text.trim().replace(',', '.');
  if (t === '') return null;
  const v = Number(t);
  return Number.isFinite(v) ? v : null;
}

/** The request from the form, or a message per field (nothing is sent then). */
export function parseDeviceRunForm(form: DeviceRunForm): DeviceRunParsed {
  const errors: DeviceRunFormErrors = {};
  if (!form.deviceId) errors.device = 'choose a rig';
  const configurations = form.order.filter((c) => form.checked.has(c));
  if (configurations.length === 0) errors.configurations = 'choose at least one configuration';
  const duration = parseNumber(form.duration);
  if (duration === null) errors.duration = 'enter a number of seconds';
  else if (duration < DEVICE_MIN_DURATION_S || duration > DEVICE_MAX_DURATION_S) {
    errors.duration = `between ${DEVICE_MIN_DURATION_S} and ${DEVICE_MAX_DURATION_S} s (the paper records 20 s)`;
  }
  const gain = parseNumber(form.gain);
  if (gain === null) errors.gain = 'enter a number';
  else if (gain < FORCE_GAIN_MIN || gain > FORCE_GAIN_MAX) errors.gain = `between ${FORCE_GAIN_MIN} and ${FORCE_GAIN_MAX}`;
  if (Object.keys(errors).length > 0 || duration === null || gain === null) return { ok: false, errors };
  return {
    ok: true,
    value: { device_id: form.deviceId, configurations: configurations.map(Number), duration_s: duration, force_gain: gain },
  };
}

/** The request's field names in the therapist's words (for the server's 422 messages). */
const FIELD_LABEL: Record<string, string> = {
  device_id: 'Rig',
  configurations: 'Configurations',
  duration_s: 'Duration per configuration [s]',
  force_gain: 'Force-loop gain',
  seed: 'Seed',
};

/**
 * Every message of a refused start, nothing lost: `{"detail": "..."}` (404, 409)
 * as it is; `{"detail": [{"loc", "msg"}]}` (422) one line per item, the field
 * named in clinical words (none for the backend's own checks, `loc: []`).
 */
export function runErrorMessage(err: unknown): string {
  if (!(err instanceof ApiError)) return errorMessage(err);
  const body = err.body;
  const detail = body !== null && typeof body === 'object' ? (body as { detail?: unknown }).detail : undefined;
  if (typeof detail === 'string' && detail.trim()) return detail.trim();
  if (!Array.isArray(detail) || detail.length === 0) return err.message;
  const lines = detail.map((item: unknown) => {
    if (typeof item === 'string') return item;
    const { loc, msg } = (item ?? {}) as { loc?: unknown; msg?: unknown };
    const text = (typeof msg === 'string' ? msg : JSON.stringify(item)).replace(/^Value error, /, '');
    const parts = Array.isArray(loc) ? loc.map(String) : [];
    if (parts.length > 0 && ['body', 'query', 'path'].includes(parts[0] ?? '')) parts.shift();
    if (parts.length === 0) return text;
    const [field, ...rest] = parts;
    const where = [FIELD_LABEL[field ?? ''] ?? field, ...rest].join(' → ');
    return `${where}: ${text}`;
  });
  return lines.join('\n');
}

export type StepState = 'waiting' | 'setting-up' | 'exciting' | 'fitting' | 'done' | 'recorded' | 'failed' | 'not-run';

export interface RunStep {
  /** 0-based place in the run. */
  index: number;
  configuration: string;
  angles: number[] | null;
  state: StepState;
  /** Of this configuration's excitation, 0..1. */
  fraction: number;
  /** The pooled fit's quality of this record, once fitted. */
  quality: DeviceQuality | null;
  sessionId: string | null;
  /** The configuration being set up, excited or (the last) fitted now. */
  current: boolean;
}

/** The run's sessions so far, in order, from whichever part of the row has them. */
export function runSessionIds(row: Identification): string[] {
  return row.session_ids ?? row.progress?.session_ids ?? row.result?.device?.session_ids ?? [];
}

/** "configuration 1 (record 1 of 2) did not complete: ..." → 0 (the failed record's index), else null. */
export function failedRecordIndex(error: string | null | undefined): number | null {
  const m = /\(record (\d+) of \d+\)/.exec(error ?? '');
  return m ? Number(m[1]) - 1 : null;
}

/** Each configuration of the run with its state, from the row (progress while running, quality once done). */
export function runSteps(row: Identification): RunStep[] {
  const sessions = runSessionIds(row);
  const base = (label: string, index: number): RunStep => ({
    index, configuration: label, angles: anglesOf(label), state: 'waiting', fraction: 0, quality: null,
    sessionId: sessions[index] ?? null, current: false,
  });
  const steps = row.configurations.map(base);
  if (row.status === 'done') {
    const quality = row.result?.device?.quality ?? [];
    return steps.map((s, i) => ({ ...s, state: 'done', fraction: 1, quality: quality[i] ?? null }));
  }
  if (row.status === 'failed') {
    const failed = failedRecordIndex(row.error);
    return steps.map((s, i) => {
      if (i === failed) return { ...s, state: 'failed' };
      if (i < sessions.length && (failed === null || i < failed)) return { ...s, state: 'recorded', fraction: 1 };
      return { ...s, state: 'not-run' };
    });
  }
  const p: RunProgress | null | undefined = row.progress;
  if (!p) return steps.map((s, i) => ({ ...s, current: i === 0 }));
  const current = Math.min(Math.max(0, p.record - 1), Math.max(0, steps.length - 1));
  const fits = p.fits ?? [];
  return steps.map((s, i) => {
    const quality = fits[i] ?? null;
    if (i < current) return { ...s, state: quality ? 'done' : 'fitting', fraction: 1, quality };
    if (i > current) return s;
    const angles = p.angles_deg && p.angles_deg.length === 3 ? [...p.angles_deg] : s.angles;
    const here = { ...s, angles, current: true, sessionId: p.session_id ?? s.sessionId };
    switch (p.stage) {
      case 'exciting':
        return { ...here, state: 'exciting', fraction: clamp01(p.fraction) };
      case 'fitting':
      case 'done':
        return { ...here, state: quality ? 'done' : 'fitting', fraction: 1, quality };
      default: // queued, setting-up
        return { ...here, state: 'setting-up' };
    }
  });
}

function clamp01(v: number): number {
  return Number.isFinite(v) ? Math.min(1, Math.max(0, v)) : 0;
}

/** A fit percentage: "97.9 %" ("—" when unknown). */
export function fitPercentText(q: Pick<DeviceQuality, 'fit_percent'> | null | undefined): string {
  const v = q?.fit_percent;
  return typeof v === 'number' && Number.isFinite(v) ? `${v.toFixed(1)} %` : '—';
}

/** Metres shown in millimetres, 2 significant digits ("—" when missing). */
export function millimetres(m: number | null | undefined, digits = 2): string {
  return typeof m === 'number' && Number.isFinite(m) ? `${sig(m * 1000, digits)} mm` : '—';
}

/**
 * The step's state in words: "waiting", "setting up", "exciting 40 %", "done · fit 97.9 %"
 * (`withFit` false: "done", for a table that has the fit in a column of its own).
 */
export function stepStateText(step: RunStep, withFit = true): string {
  switch (step.state) {
    case 'waiting':
      return 'waiting';
    case 'setting-up':
      return 'setting up';
    case 'exciting':
      return `exciting ${Math.round(step.fraction * 100)} %`;
    case 'fitting':
      return 'recorded · fitting';
    case 'done':
      return withFit && step.quality?.fit_percent !== null && step.quality?.fit_percent !== undefined
        ? `done · fit ${fitPercentText(step.quality)}`
        : 'done';
    case 'recorded':
      return 'recorded';
    case 'failed':
      return 'did not complete';
    case 'not-run':
      return 'not run';
  }
}

/** The whole run's progress [%], 0..100. */
export function overallPercent(p: Pick<RunProgress, 'overall'> | null | undefined): number {
  return p ? Math.round(clamp01(p.overall) * 100) : 0;
}

/** What the run is doing now, in one line (for the progress bar). */
export function runStatusText(row: Identification): string {
  const p = row.progress;
  if (p?.stopping) return `Stopping the run (${p.stopping}): nothing more moves`;
  if (!p || p.stage === 'queued') return 'Starting: checking the rig and designing the first excitation';
  const where = `Configuration ${p.configuration ?? '—'} (${Math.max(1, p.record)} of ${p.records})`;
  if (p.stage === 'confirm-pose') return `${where}: waiting for you to set the leg and confirm`;
  if (p.stage === 'setting-up') return `${where}: setting up the rig and the excitation`;
  if (p.stage === 'exciting') return `${where}: exciting the leg and recording (${Math.round(clamp01(p.fraction) * 100)} %)`;
  return 'All configurations recorded: fitting the joint parameters';
}

/** "The fit suggests configuration 3 next", or null before the first fit. */
export function suggestionText(suggestion: string | null | undefined): string | null {
  return suggestion ? `The fit suggests ${configurationName(suggestion)} next` : null;
}

/** The history's "Source" column. */
export function sourceLabel(row: Pick<Identification, 'source' | 'result'>): string {
  if (row.source === 'device') {
    const id = row.result?.device?.device_id;
    return id ? `pneumatic rig ${id}` : 'pneumatic rig';
  }
  if (row.source === 'rig') return 'simulated rig';
  return 'upload';
}
