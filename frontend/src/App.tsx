import { Navigate, NavLink, Route, Routes, useMatch } from 'react-router-dom';
import { SafetyBar } from './components/SafetyBar';
import { StatusBadge } from './components/StatusBadge';
import { DevicesPage } from './pages/DevicesPage';
import { LiveSessionPage } from './pages/LiveSessionPage';
import { NewSessionPage } from './pages/NewSessionPage';
import { NotFoundPage } from './pages/NotFoundPage';
import { ActiveSessionsProvider, useActiveSessions } from './session/ActiveSessions';

function TopBar() {
  const { error } = useActiveSessions();
  // "Session" stays highlighted on /session/new and /session/<id> too.
  const inSession = useMatch('/session/*') !== null;
  return (
    <header className="topbar">
      <NavLink to="/" className="brand" end>
        Rehab console
      </NavLink>
      <nav className="nav" aria-label="Main">
        <NavLink to="/" end>
          Devices
        </NavLink>
        <NavLink to="/session/new" className={() => (inSession ? 'active' : '')}>
          Session
        </NavLink>
      </nav>
      <span className="conn" data-testid="server-status">
        {error ? (
          <StatusBadge tone="danger" label="Server unreachable" title={error} />
        ) : (
          <StatusBadge tone="ok" label="Server connected" />
        )}
      </span>
    </header>
  );
}

export function App() {
  return (
    <ActiveSessionsProvider>
      <SafetyBar />
      <TopBar />
      <main className="page">
        <Routes>
          <Route path="/" element={<DevicesPage />} />
          <Route path="/session" element={<Navigate to="/session/new" replace />} />
          <Route path="/session/new" element={<NewSessionPage />} />
          <Route path="/session/:id" element={<LiveSessionPage />} />
          <Route path="*" element={<NotFoundPage />} />
        </Routes>
      </main>
    </ActiveSessionsProvider>
  );
}
