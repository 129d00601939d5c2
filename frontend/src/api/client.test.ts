import { afterEach, describe, expect, it, vi } from 'vitest';
import { ApiError, formatErrorDetail, request } from './client';

describe('formatErrorDetail', () => {
  it('uses a string detail as is', () => {
    expect(formatErrorDetail({ detail: 'device busy' }, 409)).toBe('device busy');
  });

  it('joins FastAPI 422 items with a readable location, dropping "body"', () => {
    const body = {
      detail: [
        { loc: ['body', 'gains', 'K_ad_N_per_m'], msg: 'Input should be greater than or equal to 0', type: 'x' },
        { loc: ['body', 'mode'], msg: "Input should be 'passive'", type: 'y' },
      ],
    };
    expect(formatErrorDetail(body, 422)).toBe(
      "gains → K_ad_N_per_m: Input should be greater than or equal to 0; mode: Input should be 'passive'",
    );
  });

  it('keeps a lone "body" location and numeric indices', () => {
    expect(formatErrorDetail({ detail: [{ loc: ['body'], msg: 'Field required' }] }, 422)).toBe('body: Field required');
    expect(formatErrorDetail({ detail: [{ loc: ['query', 'ids', 0], msg: 'bad' }] }, 422)).toBe('ids → 0: bad');
  });

  it('copes with items without loc or msg', () => {
    expect(formatErrorDetail({ detail: [{ msg: 'nope' }] }, 422)).toBe('nope');
    expect(formatErrorDetail({ detail: ['plain'] }, 422)).toBe('plain');
    expect(formatErrorDetail({ detail: [{ code: 7 }] }, 422)).toBe('{"code":7}');
  });

  it('falls back to the HTTP status', () => {
    expect(formatErrorDetail(undefined, 500, 'Internal Server Error')).toBe('HTTP 500 Internal Server Error');
    expect(formatErrorDetail({ message: 'x' }, 502)).toBe('HTTP 502');
    expect(formatErrorDetail({ detail: '' }, 404, 'Not Found')).toBe('HTTP 404 Not Found');
    expect(formatErrorDetail({ detail: [] }, 422)).toBe('HTTP 422');
  });

  it('stringifies an object detail', () => {
    expect(formatErrorDetail({ detail: { reason: 'estop' } }, 409)).toBe('{"reason":"estop"}');
  });
});

describe('request', () => {
  afterEach(() => vi.unstubAllGlobals());

  const stubFetch = (impl: () => Promise<Response>) => {
    const fn = vi.fn(impl);
    vi.stubGlobal('fetch', fn);
    return fn;
  };

  it('returns parsed JSON and sends a JSON body', async () => {
    const fn = stubFetch(async () => new Response(JSON.stringify({ id: 'a' }), { status: 201 }));
    await expect(request('/api/sessions', { method: 'POST', body: { x: 1 } })).resolves.toEqual({ id: 'a' });
    const init = fn.mock.calls[0] as unknown as [string, RequestInit];
    expect(init[1].method).toBe('POST');
    expect(init[1].body).toBe('{"x":1}');
    expect((init[1].headers as Record<string, string>)['Content-Type']).toBe('application/json');
  });

  it('throws ApiError with status and server detail', async () => {
    stubFetch(async () => new Response(JSON.stringify({ detail: 'device rig-1 is busy' }), { status: 409 }));
    const err = await request('/api/sessions').catch((e: unknown) => e);
    expect(err).toBeInstanceOf(ApiError);
    expect(err).toMatchObject({ status: 409, message: 'device rig-1 is busy' });
  });

  it('handles a non-JSON error body', async () => {
    stubFetch(async () => new Response('<html>bad gateway</html>', { status: 502, statusText: 'Bad Gateway' }));
    await expect(request('/api/devices')).rejects.toMatchObject({ status: 502, message: 'HTTP 502 Bad Gateway' });
  });

  it('reports a network failure as status 0', async () => {
    stubFetch(async () => {
      throw new TypeError('Failed to fetch');
    });
    await expect(request('/api/devices')).rejects.toMatchObject({ status: 0, message: 'Cannot reach the server' });
  });

  it('rethrows the caller abort untouched', async () => {
    const ctrl = new AbortController();
    stubFetch(async () => {
      ctrl.abort();
      throw new DOMException('aborted', 'AbortError');
    });
    const err = await request('/api/devices', { signal: ctrl.signal }).catch((e: unknown) => e);
    expect(err).not.toBeInstanceOf(ApiError);
  });
});
