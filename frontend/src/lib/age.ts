// Calendar dates (YYYY-MM-DD) for birth dates: no time zone, no Date parsing quirks.

export interface CalendarDate {
  y: number;
  m: number; // 1–12
  d: number; // 1–31
}

/** Strict YYYY-MM-DD of a real calendar day (so no 2023-02-29), else null. */
export function parseIsoDate(text: string): CalendarDate | null {
  const m = /^(\d{4})-(\d{2})-(\d{2})$/.exec(text.trim());
  if (!m) return null;
  const y = Number(m[1]);
  const mo = Number(m[2]);
  const d = Number(m[3]);
  if (mo < 1 || mo > 12 || d < 1) return null;
  const daysInMonth = new Date(Date.UTC(y, mo, 0)).getUTCDate();
  if (d > daysInMonth) return null;
  return { y, m: mo, d };
}

/** Today's date on this computer's calendar (not UTC). */
export function localToday(now: Date = new Date()): CalendarDate {
  return { y: now.getFullYear(), m: now.getMonth() + 1, d: now.getDate() };
}

export function formatIsoDate(c: CalendarDate): string {
  const pad = (n: number, w: number) => String(n).padStart(w, '0');
  return `${pad(c.y, 4)}-${pad(c.m, 2)}-${pad(c.d, 2)}`;
}

export function compareDates(a: CalendarDate, b: CalendarDate): number {
  return a.y - b.y || a.m - b.m || a.d - b.d;
}

/**
 * Age in whole years on `today`. Someone born on 29 February turns a year
 * older on 1 March in common years. Null for an unreadable or future date.
 */
export function ageYears(birthDate: string, today: CalendarDate = localToday()): number | null {
  const b = parseIsoDate(birthDate);
  if (!b || compareDates(b, today) > 0) return null;
  let age = today.y - b.y;
  if (today.m < b.m || (today.m === b.m && today.d < b.d)) age -= 1;
  return age;
}

/** "42 y" style text for tables; '—' when unknown. */
export function formatAge(birthDate: string, today?: CalendarDate): string {
  const a = ageYears(birthDate, today);
  return a === null ? '—' : `${a} y`;
}
