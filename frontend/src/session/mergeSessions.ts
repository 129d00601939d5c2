import type { SessionRead } from '../api/types';

/**
 * Running sessions from a poll and from copies reported by pages. A session never
 * returns to `running` once ended, so an ended copy from either source wins;
 * otherwise the poll's (usually fresher) copy is kept.
 */
export function mergeRunning(polled: readonly SessionRead[], reported: readonly SessionRead[]): SessionRead[] {
  const merged = new Map<string, SessionRead>();
  for (const s of reported) merged.set(s.id, s);
  for (const s of polled) {
    const other = merged.get(s.id);
    if (!other || other.state === 'running') merged.set(s.id, s);
  }
  return [...merged.values()].filter((s) => s.state === 'running');
}
