import { describe, expect, it } from 'vitest';
import { DEFAULT_AFTER_LOGIN, loginUrl, pathOf, safeNext, shouldRedirectOn401 } from './redirect';

describe('safeNext', () => {
  it.each([
    ['/patients/3', '/patients/3'],
    ['/sessions/ab/review?x=1#top', '/sessions/ab/review?x=1#top'],
    ['/', '/'],
    ['/login-help', '/login-help'],
  ])('follows the local path %j', (raw, want) => {
    expect(safeNext(raw)).toBe(want);
  });

  it.each([
    [null],
    [''],
    ['https://evil.example/'],
    ['//evil.example/x'],
    ['/\\evil.example'],
    ['patients'],
    ['javascript:alert(1)'],
    ['/login'],
    ['/login?next=/x'],
    ['/login/'],
    ['/pa\ntients'],
  ])('falls back for %j', (raw) => {
    expect(safeNext(raw)).toBe(DEFAULT_AFTER_LOGIN);
  });
});

describe('loginUrl', () => {
  it('keeps the page, its query and hash, to return to', () => {
    const from = pathOf({ pathname: '/patients', search: '?q=ann', hash: '#x' });
    expect(from).toBe('/patients?q=ann#x');
    const url = loginUrl(from, 'expired');
    const params = new URLSearchParams(url.split('?')[1]);
    expect(url.startsWith('/login?')).toBe(true);
    expect(params.get('next')).toBe('/patients?q=ann#x');
    expect(params.get('reason')).toBe('expired');
  });

  it('leaves out a next that is the default, the login page, or foreign', () => {
    expect(loginUrl(DEFAULT_AFTER_LOGIN)).toBe('/login');
    expect(loginUrl('/login?next=/a')).toBe('/login');
    expect(loginUrl('//evil.example')).toBe('/login');
    expect(loginUrl(null, 'signed-out')).toBe('/login?reason=signed-out');
  });

  it('round-trips through safeNext', () => {
    const from = '/sessions/9f/review?t0=1&t1=2';
    const next = new URLSearchParams(loginUrl(from).split('?')[1]).get('next');
    expect(safeNext(next)).toBe(from);
  });
});

describe('shouldRedirectOn401', () => {
  it('redirects from any page but the login page', () => {
    expect(shouldRedirectOn401('/patients/1')).toBe(true);
    expect(shouldRedirectOn401('/')).toBe(true);
    expect(shouldRedirectOn401('/login')).toBe(false);
  });
});
