import { describe, expect, it } from 'vitest';
import { validateUserForm } from './userForm';

describe('validateUserForm', () => {
  const ok = { username: ' nurse.b ', display_name: ' Nurse B ', role: 'therapist' as const, password: 'long enough 1' };
  it('builds the request', () => {
    expect(validateUserForm(ok)).toEqual({
      errors: {},
      request: { username: 'nurse.b', display_name: 'Nurse B', role: 'therapist', password: 'long enough 1' },
    });
  });
  it('checks each field like the server', () => {
    expect(validateUserForm({ ...ok, username: 'ab' }).errors.username).toMatch(/3–64/);
    expect(validateUserForm({ ...ok, username: 'has space' }).errors.username).toMatch(/3–64/);
    expect(validateUserForm({ ...ok, role: '' }).errors.role).toBe('Choose a role');
    expect(validateUserForm({ ...ok, password: 'short' }).errors.password).toBe('At least 10 characters');
    expect(validateUserForm({ ...ok, display_name: 'x'.repeat(129) }).errors.display_name).toBe('At most 128 characters');
  });
});
