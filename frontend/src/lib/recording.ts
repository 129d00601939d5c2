// Tolerant readers of the recording endpoints: the contract's names first,
// the recording reader's own names as a fallback.
import type { RecordingEvent, RecordingSummary } from '../api/recordTypes';

/** What the page shows of a summary. */
export interface SummaryView extends RecordingSummary {
  truncated: boolean;
  truncation_reason: string | null;
}

const num = (v: unknown): number | null => (typeof v === 'number' && Number.isFinite(v) ? v : null);

export function normalizeSummary(raw: unknown): SummaryView {
  const r = (raw ?? {}) as Record<string, unknown>;
  const channels = (r.channels && typeof r.channels === 'object' ? r.channels : {}) as RecordingSummary['channels'];
  const trackingMm = num(r.tracking_error_rms_mm) ?? (num(r.tracking_error_rms_m) !== null ? num(r.tracking_error_rms_m)! * 1000 : null);
  return {
    duration_s: num(r.duration_s) ?? 0,
    frames: num(r.frames) ?? 0,
    lost_frames: num(r.lost_frames) ?? 0,
    channels,
    tracking_error_rms_mm: trackingMm,
    peak_force_N: num(r.peak_force_N) ?? num(r.peak_interaction_force_N),
    events: (r.events && typeof r.events === 'object' ? r.events : {}) as Record<string, number>,
    truncated: r.truncated === true,
    truncation_reason: typeof r.truncation_reason === 'string' ? r.truncation_reason : null,
  };
}

/**
 * Events as `{t_s, kind, detail}`. An event with `t_ns` but no `t_s` is placed
 * relative to `startNs` (the first frame); other fields become the detail text.
 */
export function normalizeEvents(raw: unknown, startNs: number | null = null): RecordingEvent[] {
  if (!Array.isArray(raw)) return [];
  const out: RecordingEvent[] = [];
  for (const item of raw) {
    if (!item || typeof item !== 'object') continue;
    const e = item as Record<string, unknown>;
    let t = num(e.t_s);
    if (t === null && num(e.t_ns) !== null && startNs !== null) t = (num(e.t_ns)! - startNs) / 1e9;
    if (t === null) continue;
    // The detail is text in the contract; the server sends the event's other fields as an object.
    const fields =
      e.detail && typeof e.detail === 'object' && !Array.isArray(e.detail)
        ? Object.entries(e.detail as Record<string, unknown>)
        : Object.entries(e).filter(([k]) => !['t_s', 't_ns', 'kind', 'detail'].includes(k));
    const detail =
      typeof e.detail === 'string'
        ? e.detail
        : fields.map(([k, v]) => `${k}: ${typeof v === 'string' ? v : JSON.stringify(v)}`).join(', ');
    out.push({ t_s: t, kind: typeof e.kind === 'string' ? e.kind : 'event', detail });
  }
  return out.sort((a, b) => a.t_s - b.t_s);
}
