import { afterEach, describe, expect, it, vi } from 'vitest';
import { ApiError, api, fieldErrorsFrom422, parseRetryAfter, request, setUnauthorizedHandler } from './client';
import type { SessionCreate } from './types';

describe('parseRetryAfter', () => {
  it('reads seconds and HTTP dates', () => {
    expect(parseRetryAfter('30')).toBe(30);
    expect(parseRetryAfter(' 0 ')).toBe(0);
    const now = Date.parse('Sun, 13 Dec 2026 06:00:00 GMT');
    expect(parseRetryAfter('Sun, 13 Dec 2026 06:00:45 GMT', now)).toBe(45);
    expect(parseRetryAfter('Sun, 13 Dec 2026 05:00:00 GMT', now)).toBe(0);
  });
  it('is null when absent or unreadable', () => {
    expect(parseRetryAfter(null)).toBeNull();
    expect(parseRetryAfter('')).toBeNull();
    expect(parseRetryAfter('soon')).toBeNull();
  });
});

describe('401 handling', () => {
  afterEach(() => {
    vi.unstubAllGlobals();
    setUnauthorizedHandler(null);
  });
  const answer = (status: number, body: unknown, headers: Record<string, string> = {}) =>
    vi.stubGlobal('fetch', vi.fn(async () => new Response(JSON.stringify(body), { status, headers })));

  it('reports a 401 to the handler and still throws', async () => {
    const seen: ApiError[] = [];
    setUnauthorizedHandler((e) => seen.push(e));
    answer(401, { detail: 'not logged in or session expired' });
    await expect(request('/api/patients')).rejects.toMatchObject({ status: 401 });
    expect(seen).toHaveLength(1);
    expect(seen[0]?.message).toBe('not logged in or session expired');
  });

  it('does not report a 401 of a request that opted out (sign-in)', async () => {
    const handler = vi.fn();
    setUnauthorizedHandler(handler);
    answer(401, { detail: 'invalid username or password' });
    await expect(request('/api/auth/login', { method: 'POST', body: {}, authRedirect: false })).rejects.toMatchObject({
      status: 401,
    });
    expect(handler).not.toHaveBeenCalled();
  });

  it('does not report a 403 or 429', async () => {
    const handler = vi.fn();
    setUnauthorizedHandler(handler);
    answer(403, { detail: 'this needs the role admin' });
    await expect(request('/api/users')).rejects.toMatchObject({ status: 403 });
    answer(429, { detail: 'too many attempts' }, { 'Retry-After': '17' });
    await expect(request('/api/auth/login', { method: 'POST', authRedirect: false })).rejects.toMatchObject({
      status: 429,
      retryAfterS: 17,
    });
    expect(handler).not.toHaveBeenCalled();
  });

  it('removing a handler only removes that one', () => {
    const a = vi.fn();
    const b = vi.fn();
    const offA = setUnauthorizedHandler(a);
    setUnauthorizedHandler(b);
    offA(); // stale cleanup must not remove b
    answer(401, {});
    return request('/x').catch(() => {
      expect(b).toHaveBeenCalledTimes(1);
      expect(a).not.toHaveBeenCalled();
    });
  });
});

describe('background polls', () => {
  afterEach(() => vi.unstubAllGlobals());
  it('are marked so they need not count as activity', async () => {
    const fn = vi.fn(async () => new Response('[]', { status: 200 }));
    vi.stubGlobal('fetch', fn);
    await request('/api/sessions', { background: true });
    await request('/api/sessions');
    const headers = (i: number) => ((fn.mock.calls[i] as unknown as [string, RequestInit])[1].headers ?? {}) as Record<string, string>;
    expect(headers(0)['X-Rehab-Background']).toBe('1');
    expect(headers(1)['X-Rehab-Background']).toBeUndefined();
  });
});

describe('api.createSession', () => {
  afterEach(() => vi.unstubAllGlobals());
  const body: SessionCreate = {
    patient_id: 7,
    device_id: 'rig-1',
    mode: 'passive',
    gains: { K_ad_N_per_m: 1, C_ad_N_s_per_m: 1, M_ad_kg: 0 },
    trajectory: { kind: 'hold', amplitude_m: 0 },
  };
  it('sends the request the page built, as it is (the page names the patient)', async () => {
    const fn = vi.fn(async () => new Response('{}', { status: 201 }));
    vi.stubGlobal('fetch', fn);
    await api.createSession(body);
    const init = (fn.mock.calls[0] as unknown as [string, RequestInit])[1];
    expect(JSON.parse(init.body as string)).toEqual(body);
  });
});

describe('fieldErrorsFrom422', () => {
  it('puts messages on named fields and keeps the rest', () => {
    const body = {
      detail: [
        { loc: ['body', 'height_m'], msg: 'Input should be less than or equal to 2.5' },
        { loc: ['body', 'birth_date'], msg: 'Value error, birth date is in the future' },
        { loc: ['body'], msg: 'Value error, stroke_m must lie within the device range' },
        { loc: ['body', 'limits', 'x'], msg: 'deep' },
      ],
    };
    expect(fieldErrorsFrom422(body, ['height_m', 'birth_date', 'name'] as const)).toEqual({
      fields: { height_m: 'Input should be less than or equal to 2.5', birth_date: 'birth date is in the future' },
      rest: ['body: Value error, stroke_m must lie within the device range', 'limits → x: deep'],
    });
  });
  it('copes with a string detail', () => {
    expect(fieldErrorsFrom422({ detail: 'nope' }, ['a'])).toEqual({ fields: {}, rest: [] });
  });
});
