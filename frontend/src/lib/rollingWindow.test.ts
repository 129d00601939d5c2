import { describe, expect, it } from 'vitest';
import { rollingWindow } from './rollingWindow';

describe('rollingWindow', () => {
  const range = rollingWindow(10);
  it('fills from the left, then scrolls with the newest sample', () => {
    expect(range(null, null, null)).toEqual([0, 10]);
    expect(range(null, 0, 4)).toEqual([0, 10]);
    expect(range(null, 0, 25)).toEqual([15, 25]);
  });
});
