import type { ReactNode } from 'react';
import { Navigate, useLocation } from 'react-router-dom';
import { Button } from '../components/Button';
import { Alert } from '../components/Card';
import { useAuth } from './AuthContext';
import { loginUrl, pathOf } from './redirect';

/** Renders its children only for a signed-in user; otherwise goes to the login page and back. */
export function RequireAuth({ children }: { children: ReactNode }) {
  const { status, error, recheck } = useAuth();
  const location = useLocation();
  if (status === 'loading') {
    return (
      <main className="page">
        <p className="muted" data-testid="auth-loading">
          Checking sign-in…
        </p>
      </main>
    );
  }
  if (status === 'unreachable') {
    return (
      <main className="page">
        <Alert tone="danger" title="Cannot check who is signed in" testId="auth-error">
          {error} <Button small onClick={recheck}>Try again</Button>
        </Alert>
      </main>
    );
  }
  if (status !== 'signed-in') {
    return <Navigate to={loginUrl(pathOf(location), status === 'expired' ? 'expired' : undefined)} replace />;
  }
  return <>{children}</>;
}
