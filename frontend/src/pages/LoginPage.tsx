import { useEffect, useRef, useState, type FormEvent } from 'react';
import { Navigate, useNavigate, useSearchParams } from 'react-router-dom';
import { Button } from '../components/Button';
import { Alert, Card } from '../components/Card';
import { TextField } from '../components/Field';
import { useAuth } from '../auth/AuthContext';
import { safeNext } from '../auth/redirect';
import { loginProblem, retryLine, type LoginProblem } from '../lib/loginError';

export function LoginPage() {
  const { status, login } = useAuth();
  const [params] = useSearchParams();
  const navigate = useNavigate();
  const next = safeNext(params.get('next'));
  const reason = params.get('reason');
  const [username, setUsername] = useState('');
  const [password, setPassword] = useState('');
  const [missing, setMissing] = useState<{ username?: string; password?: string }>({});
  const [problem, setProblem] = useState<LoginProblem | null>(null);
  const [submitting, setSubmitting] = useState(false);
  const [now, setNow] = useState(() => Date.now());
  const passwordRef = useRef<HTMLInputElement>(null);

  // Tick while a rate-limit countdown is showing.
  const retryAt = problem?.retryAt ?? null;
  useEffect(() => {
    if (retryAt === null) return;
    setNow(Date.now());
    const timer = setInterval(() => setNow(Date.now()), 1000);
    return () => clearInterval(timer);
  }, [retryAt]);
  const blocked = retryAt !== null && now < retryAt;

  if (status === 'signed-in' && !submitting) return <Navigate to={next} replace />;

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    const found: typeof missing = {};
    if (!username.trim()) found.username = 'Required';
    if (!password) found.password = 'Required';
    setMissing(found);
    if (found.username || found.password || blocked) return;
    setSubmitting(true);
    setProblem(null);
    try {
      await login(username.trim(), password);
      navigate(next, { replace: true });
    } catch (err) {
      setProblem(loginProblem(err));
      setPassword('');
      setSubmitting(false);
      passwordRef.current?.focus();
    }
  };

  return (
    <div className="login-screen">
      <header className="topbar">
        <span className="brand">Rehab console</span>
      </header>
      <main className="page login-page">
        <h1>Sign in</h1>
        {reason === 'expired' && !problem && (
          <Alert tone="warning" title="Your sign-in has expired" testId="login-notice">
            Sign in again to return to the page you were on.
            <span className="alert-note">
              A therapy session that was running keeps running: stop it at the device if it must stop now.
            </span>
          </Alert>
        )}
        {reason === 'signed-out' && !problem && (
          <Alert tone="info" title="You are signed out" testId="login-notice" />
        )}
        {problem && (
          <Alert tone="danger" title={problem.title} testId="login-error">
            {problem.message}
            {problem.retryAt !== null && <> {retryLine(problem.retryAt, now)}</>}
          </Alert>
        )}
        <Card>
          <form onSubmit={onSubmit} noValidate data-testid="login-form">
            <TextField
              label="Username"
              name="username"
              autoComplete="username"
              autoCapitalize="none"
              spellCheck={false}
              autoFocus
              data-testid="login-username"
              value={username}
              onChange={(e) => {
                setUsername(e.target.value);
                setMissing((m) => ({ ...m, username: undefined }));
              }}
              error={missing.username}
            />
            <TextField
              ref={passwordRef}
              label="Password"
              name="password"
              type="password"
              autoComplete="current-password"
              data-testid="login-password"
              value={password}
              onChange={(e) => {
                setPassword(e.target.value);
                setMissing((m) => ({ ...m, password: undefined }));
              }}
              error={missing.password}
            />
            <div className="form-actions">
              <Button type="submit" variant="primary" disabled={submitting || blocked} data-testid="login-submit">
                {submitting ? 'Signing in…' : blocked ? 'Please wait' : 'Sign in'}
              </Button>
            </div>
          </form>
        </Card>
      </main>
    </div>
  );
}
