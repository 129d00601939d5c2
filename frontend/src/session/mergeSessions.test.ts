import { describe, expect, it } from 'vitest';
import type { SessionRead, SessionState } from '../api/types';
import { mergeRunning } from './mergeSessions';

const s = (id: string, state: SessionState, frames = 0) =>
  ({ id, state, device_id: 'rig-1', stats: { frames } }) as unknown as SessionRead;

describe('mergeRunning', () => {
  it('lists running sessions from either source', () => {
    const out = mergeRunning([s('a', 'running'), s('b', 'stopped')], [s('c', 'running')]);
    expect(out.map((x) => x.id).sort()).toEqual(['a', 'c']);
  });

  it('lets an ended copy win over a running one, whichever source is older', () => {
    expect(mergeRunning([s('a', 'running')], [s('a', 'estopped')])).toEqual([]);
    expect(mergeRunning([s('a', 'stopped')], [s('a', 'running')])).toEqual([]);
  });

  it('prefers the polled copy when both are running', () => {
    expect(mergeRunning([s('a', 'running', 9)], [s('a', 'running', 1)])[0]?.stats.frames).toBe(9);
  });
});
