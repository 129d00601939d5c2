import { describe, expect, it } from 'vitest';
import { ApiError } from '../api/client';
import { liveChangeErrorTitle } from './liveChangeError';

describe('live change error titles', () => {
  it('names the setting and the status', () => {
    expect(liveChangeErrorTitle(new ApiError(422, 'x'), 'gains')).toBe('Gains refused (422)');
    expect(liveChangeErrorTitle(new ApiError(422, 'x'), 'assistance')).toBe('Assistance refused (422)');
    expect(liveChangeErrorTitle(new ApiError(409, 'x'), 'gains')).toBe('The session is not running (409)');
    expect(liveChangeErrorTitle(new ApiError(0, 'x'), 'assistance')).toBe('Server not reachable');
    expect(liveChangeErrorTitle(new ApiError(500, 'x'), 'assistance')).toBe('Could not change the assistance (500)');
    expect(liveChangeErrorTitle(new Error('x'), 'gains')).toBe('Could not change the gains');
  });
});
