// Pure helpers of the EMG reference (MVC) card and of EMG shown in %MVC (reviews, summaries).
import type { EmgReference, ReferenceProgress } from '../api/emgReference';

/** The reference the next sessions use: the newest done one (the list is newest first). */
export function currentReference(rows: readonly EmgReference[]): EmgReference | null {
  return rows.find((r) => r.status === 'done') ?? null;
}

/** Online knee exoskeletons, idle ones first, then by id. */
export function kneeDevices<D extends { id: string; kind: string; online: boolean; busy_session_id?: string | null }>(
  devices: readonly D[],
): D[] {
  return devices
    .filter((d) => d.kind === 'knee_exo' && d.online)
    .sort((a, b) => Number(!!a.busy_session_id) - Number(!!b.busy_session_id) || a.id.localeCompare(b.id));
}

/** Volts in microvolts, one decimal ("—" when missing). */
export function microvolts(volts: number | null | undefined, digits = 1): string {
  if (volts === null || volts === undefined || !Number.isFinite(volts)) return '—';
  return (volts * 1e6).toFixed(digits);
}

/** A figure already in %MVC ("—" when missing). */
export function pctMvc(pct: number | null | undefined, digits = 0): string {
  if (pct === null || pct === undefined || !Number.isFinite(pct)) return '—';
  return pct.toFixed(digits);
}

/** What the patient is to do now, in the therapist's words (the card's big cue). */
export function cueText(p: ReferenceProgress | null | undefined): string {
  if (!p) return 'Starting: the exoskeleton takes the knee to its hold angle';
  const left = (end: number) => Math.max(0, end - p.t_s).toFixed(0);
  switch (p.stage) {
    case 'rest':
      return `Relax: push in ${left(p.onset_s)} s`;
    case 'contract':
      return `PUSH as hard as you can: straighten the knee (${left(p.onset_s + p.hold_s)} s)`;
    case 'relax':
      return 'Relax';
    case 'computing':
      return 'Computing the reference from the recording';
    default:
      return '';
  }
}

/** The muscles of a reference in the paper's order (known ones first). */
export function referenceMuscles(mvc: Record<string, number> | null | undefined): string[] {
  const order = ['rectus_femoris', 'vastus_medialis', 'vastus_lateralis'];
  const names = Object.keys(mvc ?? {});
  return [...order.filter((n) => names.includes(n)), ...names.filter((n) => !order.includes(n)).sort()];
}

/** The fields the backend adds to a channel's figures when a reference applies. */
export interface PctMvcFields {
  rms_pct_mvc?: number | null;
  peak_envelope_pct_mvc?: number | null;
  mean_envelope_pct_mvc?: number | null;
}

/** The reference a review or summary was normalised by. */
export interface AppliedReference {
  id: number;
  recorded_at: string | null;
  session_id: string | null;
  window_s?: number | null;
  mvc_V: Record<string, number | null>;
  mvc_rms_V: Record<string, number | null>;
}

/** A review answer's normalisation fields (absent on an older backend: volts). */
export interface Normalisation {
  normalisation?: 'mvc' | 'none' | string;
  reference?: AppliedReference | null;
}

export function isMvc(n: Normalisation | null | undefined): boolean {
  return n?.normalisation === 'mvc' && !!n.reference;
}

/** One compared quantity in %MVC: unassisted, assisted and the reduction (of the %MVC figures). */
export interface PctCompareRow {
  channel: string;
  metric: string;
  unassisted: string;
  assisted: string;
}

type PctRowIn = { channel: string } & Partial<Record<string, number | null | string>>;

/** The comparison's %MVC figures per channel (RMS, peak and mean envelope). */
export function compareRowsPctMvc(rows: readonly PctRowIn[], label: (c: string) => string = (c) => c): PctCompareRow[] {
  const out: PctCompareRow[] = [];
  const v = (x: unknown) => (typeof x === 'number' ? x : null);
  for (const r of rows) {
    for (const [key, metric] of [
      ['rms', 'RMS'],
      ['peak_envelope', 'peak envelope'],
      ['mean_envelope', 'mean envelope'],
    ] as const) {
      out.push({
        channel: label(r.channel),
        metric,
        unassisted: pctMvc(v(r[`unassisted_${key}_pct_mvc`]), 1),
        assisted: pctMvc(v(r[`assisted_${key}_pct_mvc`]), 1),
      });
    }
  }
  return out;
}
