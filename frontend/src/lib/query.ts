// Query strings for the records API. Pure, so they are unit-tested.

/** `?q=` for the patient list; empty (no `?`) when there is nothing to search for. */
export function patientsQuery(q: string): string {
  const text = q.trim();
  return text ? `?${new URLSearchParams({ q: text }).toString()}` : '';
}

export interface SeriesWindow {
  t0: number;
  t1: number;
}

/** Largest `max_points` asked for; the server may send fewer. */
export const MAX_SERIES_POINTS = 2000;

/**
 * Query of `GET /api/sessions/{id}/recording/series`. Times are clamped to
 * [0, duration] when a duration is known, rounded to the millisecond, and the
 * window is never empty; `maxPoints` is clamped to 10–2000.
 */
export function seriesQuery(
  channels: readonly string[],
  win: SeriesWindow,
  maxPoints: number,
  durationS?: number | null,
): string {
  let t0 = Math.max(0, Math.min(win.t0, win.t1));
  let t1 = Math.max(win.t0, win.t1);
  if (durationS != null && Number.isFinite(durationS) && durationS > 0) {
    t0 = Math.min(t0, durationS);
    t1 = Math.min(t1, durationS);
  }
  if (t1 - t0 < 0.001) t1 = t0 + 0.001;
  const round = (n: number) => String(Math.round(n * 1000) / 1000);
  const points = Math.max(10, Math.min(MAX_SERIES_POINTS, Math.round(Number.isFinite(maxPoints) ? maxPoints : 0)));
  const params = new URLSearchParams();
  params.set('channels', channels.join(','));
  params.set('t0', round(t0));
  params.set('t1', round(t1));
  params.set('max_points', String(points));
  // URLSearchParams encodes the commas; the server decodes them, but keep the URL readable.
  return `?${params.toString().replace(/%2C/g, ',')}`;
}

/** Audit filters as typed in the form (and kept in the page's URL). */
export interface AuditFilters {
  actor: string;
  action: string;
  patient_id: string;
  /** `datetime-local` text (local time, no zone), or '' */
  since: string;
  until: string;
}

export const EMPTY_AUDIT_FILTERS: AuditFilters = { actor: '', action: '', patient_id: '', since: '', until: '' };

export const AUDIT_PAGE_SIZE = 100;

/** Local `datetime-local` text to an ISO instant; null when empty or unreadable. */
export function localDateTimeToIso(text: string): string | null {
  const t = text.trim();
  if (!/^\d{4}-\d{2}-\d{2}(T\d{2}:\d{2}(:\d{2}(\.\d+)?)?)?$/.test(t)) return null;
  // A date alone would be read as UTC midnight; a date-time without zone as local time.
  const d = new Date(t.includes('T') ? t : `${t}T00:00`);
  return Number.isNaN(d.getTime()) ? null : d.toISOString();
}

/** Query of `GET /api/audit`: empty filters are left out; a bad patient id or date is left out too. */
export function auditQuery(f: AuditFilters, offset: number, limit: number = AUDIT_PAGE_SIZE): string {
  const params = new URLSearchParams();
  if (f.actor.trim()) params.set('actor', f.actor.trim());
  if (f.action.trim()) params.set('action', f.action.trim());
  if (/^\d+$/.test(f.patient_id.trim())) params.set('patient_id', f.patient_id.trim());
  const since = localDateTimeToIso(f.since);
  if (since) params.set('since', since);
  const until = localDateTimeToIso(f.until);
  if (until) params.set('until', until);
  params.set('limit', String(limit));
  params.set('offset', String(Math.max(0, Math.floor(offset))));
  return `?${params.toString()}`;
}

/** Problems with the audit filters worth telling the user before asking the server. */
export function auditFilterErrors(f: AuditFilters): Partial<Record<keyof AuditFilters, string>> {
  const errors: Partial<Record<keyof AuditFilters, string>> = {};
  if (f.patient_id.trim() && !/^\d+$/.test(f.patient_id.trim())) errors.patient_id = 'A patient id is a whole number';
  if (f.since.trim() && !localDateTimeToIso(f.since)) errors.since = 'Enter a date and time';
  if (f.until.trim() && !localDateTimeToIso(f.until)) errors.until = 'Enter a date and time';
  const since = localDateTimeToIso(f.since);
  const until = localDateTimeToIso(f.until);
  if (since && until && since > until) errors.until = 'Must be after “since”';
  return errors;
}

/** Audit filters from / to the page's URL search params (same names as the API). */
export function auditFiltersFromParams(p: URLSearchParams): { filters: AuditFilters; offset: number } {
  const filters: AuditFilters = {
    actor: p.get('actor') ?? '',
    action: p.get('action') ?? '',
    patient_id: p.get('patient_id') ?? '',
    since: p.get('since') ?? '',
    until: p.get('until') ?? '',
  };
  const raw = Number(p.get('offset') ?? '0');
  return { filters, offset: Number.isInteger(raw) && raw > 0 ? raw : 0 };
}

export function auditFiltersToParams(f: AuditFilters, offset: number): URLSearchParams {
  const p = new URLSearchParams();
  for (const [k, v] of Object.entries(f) as [keyof AuditFilters, string][]) if (v.trim()) p.set(k, v.trim());
  if (offset > 0) p.set('offset', String(offset));
  return p;
}
