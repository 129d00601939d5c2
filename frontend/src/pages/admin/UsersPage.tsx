import { useState, type FormEvent } from 'react';
import { ApiError, errorMessage, fieldErrorsFrom422 } from '../../api/client';
import { users as usersApi } from '../../api/records';
import { ROLES, type Role, type User, type UserPatch } from '../../api/recordTypes';
import { useUser } from '../../auth/AuthContext';
import { ROLE_LABEL } from '../../auth/roles';
import { Button } from '../../components/Button';
import { Alert, Card } from '../../components/Card';
import { SelectField, TextField } from '../../components/Field';
import { StatusBadge } from '../../components/StatusBadge';
import { formatDateTime } from '../../lib/format';
import { useLoad } from '../../lib/useLoad';
import {
  EMPTY_USER_FORM,
  MIN_PASSWORD_LENGTH,
  passwordProblem,
  validateUserForm,
  type UserFormErrors,
  type UserFormField,
  type UserFormValues,
} from '../../lib/userForm';

const USER_FIELDS: readonly UserFormField[] = ['username', 'display_name', 'role', 'password'];

function CreateUserForm({ onCreated }: { onCreated: (u: User) => void }) {
  const [values, setValues] = useState<UserFormValues>(EMPTY_USER_FORM);
  const [errors, setErrors] = useState<UserFormErrors>({});
  const [serverError, setServerError] = useState<string | null>(null);
  const [saving, setSaving] = useState(false);
  const [created, setCreated] = useState<string | null>(null);

  const set = (field: UserFormField) => (e: { target: { value: string } }) => {
    const value = e.target.value;
    setValues((v) => ({ ...v, [field]: value }));
    setErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
  };

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    const { errors: found, request } = validateUserForm(values);
    setErrors(found);
    setCreated(null);
    if (!request) return;
    setSaving(true);
    setServerError(null);
    try {
      const u = await usersApi.create(request);
      onCreated(u);
      setCreated(u.username);
      setValues(EMPTY_USER_FORM);
    } catch (err) {
      if (err instanceof ApiError && err.status === 422) {
        const mapped = fieldErrorsFrom422(err.body, USER_FIELDS);
        setErrors(mapped.fields);
        setServerError(mapped.rest.length ? mapped.rest.join('; ') : 'Check the marked fields.');
      } else {
        setServerError(errorMessage(err));
      }
    } finally {
      setSaving(false);
    }
  };

  return (
    <Card title="New account">
      <form onSubmit={onSubmit} noValidate data-testid="user-form">
        {serverError && (
          <Alert tone="danger" title="Account not created" testId="user-form-error">
            {serverError}
          </Alert>
        )}
        {created && (
          <Alert tone="info" title={`Account ${created} created`} testId="user-created">
            Give the password to its owner in person.
          </Alert>
        )}
        <div className="form-row">
          <TextField
            label="Username"
            name="username"
            autoComplete="off"
            autoCapitalize="none"
            spellCheck={false}
            data-testid="user-form-username"
            value={values.username}
            onChange={set('username')}
            error={errors.username}
          />
          <TextField
            label="Display name"
            name="display_name"
            autoComplete="off"
            data-testid="user-form-display_name"
            value={values.display_name}
            onChange={set('display_name')}
            error={errors.display_name}
          />
          <SelectField
            label="Role"
            name="role"
            data-testid="user-form-role"
            value={values.role}
            onChange={set('role')}
            error={errors.role}
          >
            <option value="">Choose</option>
            {ROLES.map((r) => (
              <option key={r} value={r}>
                {ROLE_LABEL[r]}
              </option>
            ))}
          </SelectField>
          <TextField
            label="Initial password"
            name="new-password"
            type="password"
            autoComplete="new-password"
            data-testid="user-form-password"
            value={values.password}
            onChange={set('password')}
            error={errors.password}
            hint={`At least ${MIN_PASSWORD_LENGTH} characters`}
          />
        </div>
        <div className="form-actions">
          <Button type="submit" variant="primary" disabled={saving} data-testid="user-create">
            {saving ? 'Creating…' : 'Create account'}
          </Button>
        </div>
      </form>
    </Card>
  );
}

function UserRow({ user, self, onChanged }: { user: User; self: boolean; onChanged: (u: User) => void }) {
  const [busy, setBusy] = useState(false);
  const [error, setError] = useState<string | null>(null);
  const [pwOpen, setPwOpen] = useState(false);
  const [pw, setPw] = useState('');
  const [pwError, setPwError] = useState<string | null>(null);
  const [note, setNote] = useState<string | null>(null);

  const patch = async (body: UserPatch, done?: string) => {
    setBusy(true);
    setError(null);
    setNote(null);
    try {
      onChanged(await usersApi.patch(user.id, body));
      if (done) setNote(done);
      return true;
    } catch (err) {
      setError(errorMessage(err));
      return false;
    } finally {
      setBusy(false);
    }
  };

  const selfTitle = self ? 'You cannot change your own role or deactivate yourself here' : undefined;
  return (
    <tr data-testid={`user-row-${user.id}`} className={user.active ? undefined : 'row-inactive'}>
      <td>
        <strong className="mono">{user.username}</strong>
        {self && <span className="muted"> (you)</span>}
      </td>
      <td>{user.display_name || <span className="muted">—</span>}</td>
      <td>
        <select
          className="cell-select"
          aria-label={`Role of ${user.username}`}
          value={user.role}
          disabled={busy || self}
          title={selfTitle}
          onChange={(e) => void patch({ role: e.target.value as Role })}
          data-testid={`user-role-${user.id}`}
        >
          {ROLES.map((r) => (
            <option key={r} value={r}>
              {ROLE_LABEL[r]}
            </option>
          ))}
        </select>
      </td>
      <td>
        {user.active ? <StatusBadge tone="ok" label="active" /> : <StatusBadge tone="neutral" label="deactivated" />}
      </td>
      <td className="muted">{formatDateTime(user.created_at)}</td>
      <td>
        <div className="row-actions">
          <Button
            small
            disabled={busy || self}
            title={selfTitle}
            onClick={() => void patch({ active: !user.active })}
            data-testid={`user-active-${user.id}`}
          >
            {user.active ? 'Deactivate' : 'Reactivate'}
          </Button>
          <Button small disabled={busy} onClick={() => setPwOpen((o) => !o)} data-testid={`user-password-${user.id}`}>
            Set password
          </Button>
        </div>
        {pwOpen && (
          <form
            className="inline-form"
            onSubmit={async (e) => {
              e.preventDefault();
              const problem = passwordProblem(pw);
              setPwError(problem);
              if (problem) return;
              if (await patch({ password: pw }, 'Password changed')) {
                setPw('');
                setPwOpen(false);
              }
            }}
          >
            <input
              type="password"
              autoComplete="new-password"
              aria-label={`New password for ${user.username}`}
              placeholder="New password"
              value={pw}
              onChange={(e) => {
                setPw(e.target.value);
                setPwError(null);
              }}
              data-testid={`user-password-input-${user.id}`}
            />
            <Button small type="submit" variant="primary" disabled={busy} data-testid={`user-password-save-${user.id}`}>
              Save
            </Button>
            {pwError && <span className="field-error">{pwError}</span>}
          </form>
        )}
        {error && (
          <div className="field-error" role="alert">
            {error}
          </div>
        )}
        {note && (
          <div className="saved-note" role="status">
            {note}
          </div>
        )}
      </td>
    </tr>
  );
}

export function UsersPage() {
  const me = useUser();
  const list = useLoad((signal) => usersApi.list(signal), []);
  const all = list.data;
  const replace = (u: User) => {
    const rows = all ?? [];
    list.setData(rows.some((x) => x.id === u.id) ? rows.map((x) => (x.id === u.id ? u : x)) : [...rows, u]);
  };
  return (
    <>
      <CreateUserForm onCreated={replace} />
      <Card title="Accounts">
        {list.error && (
          <Alert tone="danger" title="Could not load accounts">
            {list.error}
          </Alert>
        )}
        {!all ? (
          !list.error && <p className="muted">Loading accounts…</p>
        ) : (
          <div className="table-wrap">
            <table className="table" data-testid="users-table">
              <thead>
                <tr>
                  <th scope="col">Username</th>
                  <th scope="col">Display name</th>
                  <th scope="col">Role</th>
                  <th scope="col">Status</th>
                  <th scope="col">Created</th>
                  <th scope="col">Actions</th>
                </tr>
              </thead>
              <tbody>
                {all.map((u) => (
                  <UserRow key={u.id} user={u} self={u.id === me.id} onChanged={replace} />
                ))}
              </tbody>
            </table>
          </div>
        )}
      </Card>
    </>
  );
}
