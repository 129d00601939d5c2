import { useEffect, useState } from 'react';
import { errorMessage } from '../../api/client';
import { users as usersApi } from '../../api/records';
import type { Assignments, Role, User } from '../../api/recordTypes';
import { useLoad } from '../../lib/useLoad';
import { Button } from '../Button';
import { Alert } from '../Card';

function toggle(ids: number[], id: number, on: boolean): number[] {
  const rest = ids.filter((x) => x !== id);
  return on ? [...rest, id].sort((a, b) => a - b) : rest;
}

function sameSet(a: readonly number[], b: readonly number[]): boolean {
  return a.length === b.length && [...a].sort().join(',') === [...b].sort().join(',');
}

/** Users who can take a slot: those of the role, plus anyone already in it (so they can be removed). */
function candidates(all: readonly User[], role: Role, assigned: readonly number[]): User[] {
  return all.filter((u) => (u.role === role && u.active) || assigned.includes(u.id));
}

function Checklist({
  kind,
  people,
  selected,
  onChange,
}: {
  kind: 'therapist' | 'viewer';
  people: User[];
  selected: number[];
  onChange: (ids: number[]) => void;
}) {
  if (people.length === 0) return <p className="muted">No {kind} accounts yet.</p>;
  return (
    <ul className="checklist">
      {people.map((u) => (
        <li key={u.id}>
          <label>
            <input
              type="checkbox"
              checked={selected.includes(u.id)}
              onChange={(e) => onChange(toggle(selected, u.id, e.target.checked))}
              data-testid={`assign-${kind}-${u.id}`}
            />
            {u.display_name || u.username} <span className="muted">({u.username})</span>
            {!u.active && <span className="muted"> — deactivated</span>}
            {u.role !== kind && <span className="muted"> — now {u.role}</span>}
          </label>
        </li>
      ))}
    </ul>
  );
}

/** Admin: pick the therapists and viewers of one patient. */
export function AssignmentsEditor({
  current,
  onSave,
}: {
  current: Assignments;
  onSave: (next: Assignments) => Promise<void>;
}) {
  const all = useLoad((signal) => usersApi.list(signal), []);
  const [therapists, setTherapists] = useState(current.therapist_ids);
  const [viewers, setViewers] = useState(current.viewer_ids);
  const [saving, setSaving] = useState(false);
  const [error, setError] = useState<string | null>(null);
  const [saved, setSaved] = useState(false);

  // A different patient (or a fresh copy from the server) resets the choice.
  const key = `${current.therapist_ids.join(',')}|${current.viewer_ids.join(',')}`;
  useEffect(() => {
    setTherapists(current.therapist_ids);
    setViewers(current.viewer_ids);
  }, [key]);

  const dirty = !sameSet(therapists, current.therapist_ids) || !sameSet(viewers, current.viewer_ids);

  const save = async () => {
    setSaving(true);
    setError(null);
    setSaved(false);
    try {
      await onSave({ therapist_ids: therapists, viewer_ids: viewers });
      setSaved(true);
    } catch (err) {
      setError(errorMessage(err));
    } finally {
      setSaving(false);
    }
  };

  if (all.error) {
    return (
      <Alert tone="danger" title="Could not load user accounts">
        {all.error}
      </Alert>
    );
  }
  if (!all.data) return <p className="muted">Loading accounts…</p>;
  return (
    <div data-testid="assignments-editor">
      {error && (
        <Alert tone="danger" title="Assignments not saved" testId="assignments-error">
          {error}
        </Alert>
      )}
      <div className="grid-even">
        <fieldset>
          <legend>Therapists</legend>
          <Checklist
            kind="therapist"
            people={candidates(all.data, 'therapist', current.therapist_ids)}
            selected={therapists}
            onChange={(ids) => {
              setTherapists(ids);
              setSaved(false);
            }}
          />
        </fieldset>
        <fieldset>
          <legend>Viewers (read-only access)</legend>
          <Checklist
            kind="viewer"
            people={candidates(all.data, 'viewer', current.viewer_ids)}
            selected={viewers}
            onChange={(ids) => {
              setViewers(ids);
              setSaved(false);
            }}
          />
        </fieldset>
      </div>
      <div className="form-actions">
        <Button variant="primary" onClick={() => void save()} disabled={saving || !dirty} data-testid="assignments-save">
          {saving ? 'Saving…' : 'Save assignments'}
        </Button>
        {saved && !dirty && (
          <span className="saved-note" role="status" data-testid="assignments-saved">
            Saved
          </span>
        )}
      </div>
    </div>
  );
}

/** Non-admins cannot list accounts, so staff are shown by id. */
export function StaffIds({ ids, me }: { ids: readonly number[]; me: number }) {
  if (ids.length === 0) return <span className="muted">none</span>;
  return (
    <>
      {ids.map((id, i) => (
        <span key={id}>
          {i > 0 && ', '}
          {id === me ? <strong>you</strong> : `user #${id}`}
        </span>
      ))}
    </>
  );
}
