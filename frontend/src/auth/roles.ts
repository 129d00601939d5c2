// Role checks for the UI. They only hide what would be refused: the server decides.
import type { Role, User } from '../api/recordTypes';

type Who = Pick<User, 'role'> | null | undefined;

const is = (u: Who, ...roles: Role[]) => !!u && roles.includes(u.role);

export const isAdmin = (u: Who) => is(u, 'admin');
/** Create and edit patients, their limits and anthropometrics; start sessions. */
export const canEditPatients = (u: Who) => is(u, 'admin', 'therapist');
export const canStartSessions = (u: Who) => is(u, 'admin', 'therapist');
/** Stop is for who runs sessions; E-STOP stays for everyone who can see one. */
export const canStopSessions = (u: Who) => is(u, 'admin', 'therapist');

export const ROLE_LABEL: Record<Role, string> = {
  admin: 'Administrator',
  therapist: 'Therapist',
  viewer: 'Viewer',
};
