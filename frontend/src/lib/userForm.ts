import { ROLES, type Role, type UserCreate } from '../api/recordTypes';

export interface UserFormValues {
  username: string;
  display_name: string;
  role: Role | '';
  password: string;
}

export type UserFormField = keyof UserFormValues;
export type UserFormErrors = Partial<Record<UserFormField, string>>;

export const EMPTY_USER_FORM: UserFormValues = { username: '', display_name: '', role: '', password: '' };
export const MIN_PASSWORD_LENGTH = 10;
const USERNAME_RE = /^[A-Za-z0-9_.@-]{3,64}$/;

export function passwordProblem(password: string): string | null {
  if (password.length < MIN_PASSWORD_LENGTH) return `At least ${MIN_PASSWORD_LENGTH} characters`;
  if (password.length > 256) return 'At most 256 characters';
  return null;
}

export function validateUserForm(v: UserFormValues): { errors: UserFormErrors; request: UserCreate | null } {
  const errors: UserFormErrors = {};
  const username = v.username.trim();
  if (!username) errors.username = 'Required';
  else if (!USERNAME_RE.test(username)) errors.username = '3–64 letters, digits or . _ @ -';
  const display = v.display_name.trim();
  if (display.length > 128) errors.display_name = 'At most 128 characters';
  if (!(ROLES as readonly string[]).includes(v.role)) errors.role = 'Choose a role';
  const pw = passwordProblem(v.password);
  if (pw) errors.password = pw;
  if (Object.keys(errors).length > 0) return { errors, request: null };
  return { errors, request: { username, display_name: display, role: v.role as Role, password: v.password } };
}
