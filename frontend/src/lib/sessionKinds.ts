// The device kinds a session can be started on from the New session page, and their names.

/** Every kind the backend runs sessions on (backend/session/kinds). */
export const SESSION_KINDS: ReadonlySet<string> = new Set(['pneumatic', 'knee_exo', 'cable']);

/** What the pages call each kind. */
export const KIND_NAMES: Readonly<Record<string, string>> = {
  pneumatic: 'pneumatic rig',
  knee_exo: 'knee exoskeleton',
  cable: 'cable robot',
};
