import { ApiError } from '../api/client';

/**
 * The alert title for a refused live change of a running session (the rig's gains,
 * the knee's assistance): `what` names the setting ("gains", "assistance").
 */
export function liveChangeErrorTitle(err: unknown, what: string): string {
  if (!(err instanceof ApiError)) return `Could not change the ${what}`;
  switch (err.status) {
    case 0:
      return 'Server not reachable';
    case 409:
      return 'The session is not running (409)';
    case 422:
      return `${what.charAt(0).toUpperCase()}${what.slice(1)} refused (422)`;
    default:
      return `Could not change the ${what} (${err.status})`;
  }
}
