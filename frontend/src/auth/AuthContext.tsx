import { createContext, useCallback, useContext, useEffect, useMemo, useRef, useState, type ReactNode } from 'react';
import { useNavigate } from 'react-router-dom';
import { ApiError, errorMessage, setUnauthorizedHandler } from '../api/client';
import { auth } from '../api/records';
import type { User } from '../api/recordTypes';
import { loginUrl, shouldRedirectOn401 } from './redirect';

/** `expired`: a request was answered 401 while signed in. */
type Status = 'loading' | 'signed-in' | 'signed-out' | 'expired' | 'unreachable';

interface AuthValue {
  status: Status;
  user: User | null;
  /** Why the start-up check failed when `status` is `unreachable`. */
  error: string | null;
  /** Resolves with the user; rejects with the ApiError (401 wrong credentials, 429 rate-limited). */
  login: (username: string, password: string) => Promise<User>;
  logout: () => Promise<void>;
  /** Ask the server again who is signed in. */
  recheck: () => void;
}

const Ctx = createContext<AuthValue | null>(null);

export function AuthProvider({ children }: { children: ReactNode }) {
  const navigate = useNavigate();
  const [status, setStatus] = useState<Status>('loading');
  const [user, setUser] = useState<User | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [nonce, setNonce] = useState(0);
  const navigateRef = useRef(navigate);
  navigateRef.current = navigate;

  useEffect(() => {
    const ctrl = new AbortController();
    setStatus('loading');
    auth
      .me(ctrl.signal)
      .then(({ user: u }) => {
        setUser(u);
        setStatus('signed-in');
      })
      .catch((err: unknown) => {
        if (ctrl.signal.aborted) return;
        setUser(null);
        if (err instanceof ApiError && err.status === 401) {
          setStatus('signed-out');
        } else {
          setError(errorMessage(err));
          setStatus('unreachable');
        }
      });
    return () => ctrl.abort();
  }, [nonce]);

  // Any 401 from any request: the session is gone. RequireAuth then sends the user to
  // the login page, remembering the page they were on.
  useEffect(
    () =>
      setUnauthorizedHandler(() => {
        if (!shouldRedirectOn401(window.location.pathname)) return;
        setUser(null);
        setStatus((s) => (s === 'signed-in' || s === 'expired' ? 'expired' : s));
      }),
    [],
  );

  const login = useCallback(async (username: string, password: string) => {
    const { user: u } = await auth.login(username, password);
    setUser(u);
    setError(null);
    setStatus('signed-in');
    return u;
  }, []);

  const logout = useCallback(async () => {
    try {
      await auth.logout();
    } catch {
      // Signed out locally either way; an expired session is already signed out on the server.
    }
    setUser(null);
    setStatus('signed-out');
    navigateRef.current(loginUrl(null, 'signed-out'), { replace: true });
  }, []);

  const recheck = useCallback(() => setNonce((n) => n + 1), []);

  const value = useMemo<AuthValue>(
    () => ({ status, user, error, login, logout, recheck }),
    [status, user, error, login, logout, recheck],
  );
  return <Ctx.Provider value={value}>{children}</Ctx.Provider>;
}

export function useAuth(): AuthValue {
  const v = useContext(Ctx);
  if (!v) throw new Error('useAuth must be used inside AuthProvider');
  return v;
}

/** The signed-in user; only for components rendered behind RequireAuth. */
export function useUser(): User {
  const { user } = useAuth();
  if (!user) throw new Error('useUser outside a signed-in area');
  return user;
}
