import { describe, expect, it } from 'vitest';
import { ApiError } from '../api/client';
import { formatWait, loginProblem, retryLine } from './loginError';

describe('loginProblem', () => {
  const now = 1_000_000;
  it('explains a 401 without blocking', () => {
    expect(loginProblem(new ApiError(401, 'invalid username or password'), now)).toMatchObject({
      title: 'Sign-in failed',
      retryAt: null,
    });
  });
  it('blocks for Retry-After seconds on 429, else a minute', () => {
    expect(loginProblem(new ApiError(429, 'too many', 42), now).retryAt).toBe(now + 42_000);
    expect(loginProblem(new ApiError(429, 'too many'), now).retryAt).toBe(now + 60_000);
  });
  it('reports other failures as they are', () => {
    expect(loginProblem(new ApiError(0, 'Cannot reach the server'), now).title).toBe('Server not reachable');
    expect(loginProblem(new ApiError(500, 'boom'), now)).toMatchObject({ title: 'Sign-in failed (500)', message: 'boom' });
    expect(loginProblem(new Error('odd'), now).message).toBe('odd');
  });
});

describe('retry text', () => {
  it('formats the wait', () => {
    expect(formatWait(0.2)).toBe('1 s');
    expect(formatWait(59)).toBe('59 s');
    expect(formatWait(60)).toBe('1 min');
    expect(formatWait(125)).toBe('2 min 5 s');
  });
  it('counts down, then says go', () => {
    expect(retryLine(10_000, 0)).toMatch(/^Try again in 10 s \(at .+\)\.$/);
    expect(retryLine(10_000, 10_000)).toBe('You can try again now.');
  });
});
