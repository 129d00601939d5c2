import { useEffect, type ReactNode } from 'react';
import { Navigate, NavLink, Outlet, Route, Routes, useLocation, useMatch } from 'react-router-dom';
import { AuthProvider, useAuth, useUser } from './auth/AuthContext';
import { RequireAuth } from './auth/RequireAuth';
import { isAdmin, ROLE_LABEL } from './auth/roles';
import { Button } from './components/Button';
import { SafetyBar } from './components/SafetyBar';
import { StatusBadge } from './components/StatusBadge';
import { AdminLayout } from './pages/admin/AdminLayout';
import { AssistDesignPage } from './pages/AssistDesignPage';
import { AssignmentsAdminPage } from './pages/admin/AssignmentsAdminPage';
import { AuditPage } from './pages/admin/AuditPage';
import { UsersPage } from './pages/admin/UsersPage';
import { DevicesPage } from './pages/DevicesPage';
import { LiveSessionPage } from './pages/LiveSessionPage';
import { LoginPage } from './pages/LoginPage';
import { NewPatientPage } from './pages/NewPatientPage';
import { NewSessionRoute } from './pages/NewSessionRoute';
import { NotFoundPage } from './pages/NotFoundPage';
import { ProgressPage } from './pages/ProgressPage';
import { IdentificationPage } from './pages/IdentificationPage';
import { PatientProfilePage } from './pages/PatientProfilePage';
import { PatientsPage } from './pages/PatientsPage';
import { SessionReviewPage } from './pages/SessionReviewPage';
import { ActiveSessionsProvider, useActiveSessions } from './session/ActiveSessions';

function UserMenu() {
  const user = useUser();
  const { logout } = useAuth();
  return (
    <div className="user-menu" data-testid="user-menu">
      <span className="user-name">
        <span data-testid="user-display-name">{user.display_name || user.username}</span>
        <span className="user-role" data-testid="user-role">
          {ROLE_LABEL[user.role] ?? user.role}
        </span>
      </span>
      <Button small className="btn-on-dark" onClick={() => void logout()} data-testid="btn-logout">
        Log out
      </Button>
    </div>
  );
}

function TopBar() {
  const { error } = useActiveSessions();
  const user = useUser();
  // "Session" stays highlighted on /session/new and /session/<id> too.
  const inSession = useMatch('/session/*') !== null;
  return (
    <header className="topbar">
      <NavLink to="/patients" className="brand">
        Rehab console
      </NavLink>
      <nav className="nav" aria-label="Main">
        <NavLink to="/patients" data-testid="nav-patients">
          Patients
        </NavLink>
        <NavLink to="/" end data-testid="nav-devices">
          Devices
        </NavLink>
        <NavLink to="/session/new" className={() => (inSession ? 'active' : '')} data-testid="nav-session">
          Session
        </NavLink>
        <NavLink to="/assist/design" data-testid="nav-design">
          Design
        </NavLink>
        {isAdmin(user) && (
          <NavLink to="/admin" data-testid="nav-admin">
            Admin
          </NavLink>
        )}
      </nav>
      <span className="conn" data-testid="server-status">
        {error ? (
          <StatusBadge tone="danger" label="Server unreachable" title={error} />
        ) : (
          <StatusBadge tone="ok" label="Connected" title="The server answers" />
        )}
      </span>
      <UserMenu />
    </header>
  );
}

/** A new page starts at its top (the router keeps the old scroll position otherwise). */
function ScrollToTop() {
  const { pathname } = useLocation();
  useEffect(() => {
    window.scrollTo(0, 0);
  }, [pathname]);
  return null;
}

/** Everything behind sign-in: safety bar, top bar, the page. */
function Shell() {
  return (
    <ActiveSessionsProvider>
      <ScrollToTop />
      <SafetyBar />
      <TopBar />
      <main className="page">
        <Outlet />
      </main>
    </ActiveSessionsProvider>
  );
}

function RequireAdmin({ children }: { children: ReactNode }) {
  const user = useUser();
  if (!isAdmin(user)) {
    return (
      <>
        <h1>Administration</h1>
        <p data-testid="admin-forbidden">Only administrators can open this page.</p>
      </>
    );
  }
  return <>{children}</>;
}

export function App() {
  return (
    <AuthProvider>
      <Routes>
        <Route path="/login" element={<LoginPage />} />
        <Route
          element={
            <RequireAuth>
              <Shell />
            </RequireAuth>
          }
        >
          <Route path="/" element={<DevicesPage />} />
          <Route path="/devices" element={<Navigate to="/" replace />} />
          <Route path="/patients" element={<PatientsPage />} />
          <Route path="/patients/new" element={<NewPatientPage />} />
          <Route path="/patients/:id" element={<PatientProfilePage />} />
          <Route path="/patients/:id/identification" element={<IdentificationPage />} />
          <Route path="/patients/:id/progress" element={<ProgressPage />} />
          <Route path="/session" element={<Navigate to="/session/new" replace />} />
          <Route path="/session/new" element={<NewSessionRoute />} />
          <Route path="/session/:id" element={<LiveSessionPage />} />
          <Route path="/sessions/:id/review" element={<SessionReviewPage />} />
          <Route path="/assist/design" element={<AssistDesignPage />} />
          <Route
            path="/admin"
            element={
              <RequireAdmin>
                <AdminLayout />
              </RequireAdmin>
            }
          >
            <Route index element={<Navigate to="users" replace />} />
            <Route path="users" element={<UsersPage />} />
            <Route path="assignments" element={<AssignmentsAdminPage />} />
            <Route path="audit" element={<AuditPage />} />
          </Route>
          <Route path="*" element={<NotFoundPage />} />
        </Route>
      </Routes>
    </AuthProvider>
  );
}
