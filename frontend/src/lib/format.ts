/**
 * An instant from the server. Timestamps without a zone (some rows come back
 * from SQLite that way) are UTC, not this computer's local time.
 */
export function parseInstant(iso: string): Date {
  const t = iso.trim();
  const zoned = /(Z|[+-]\d{2}:?\d{2})$/i.test(t) || !/T\d{2}:\d{2}/.test(t);
  return new Date(zoned ? t : `${t}Z`);
}

/** Local date and time of an ISO instant; the text itself when unreadable; '—' when empty. */
export function formatDateTime(iso: string | null | undefined, seconds = false): string {
  if (!iso) return '—';
  const d = parseInstant(iso);
  return Number.isNaN(d.getTime())
    ? iso
    : d.toLocaleString([], { dateStyle: 'medium', timeStyle: seconds ? 'medium' : 'short' });
}

/** Fixed decimals, '—' for null / NaN. */
export function fixed(value: number | null | undefined, digits: number): string {
  return typeof value === 'number' && Number.isFinite(value) ? value.toFixed(digits) : '—';
}
