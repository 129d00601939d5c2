import { NavLink, Outlet } from 'react-router-dom';

export function AdminLayout() {
  return (
    <>
      <div className="page-header">
        <h1>Administration</h1>
      </div>
      <nav className="subnav" aria-label="Administration">
        <NavLink to="/admin/users" data-testid="admin-nav-users">
          Users
        </NavLink>
        <NavLink to="/admin/assignments" data-testid="admin-nav-assignments">
          Patient assignments
        </NavLink>
        <NavLink to="/admin/audit" data-testid="admin-nav-audit">
          Audit log
        </NavLink>
      </nav>
      <Outlet />
    </>
  );
}
