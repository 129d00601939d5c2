import type { Identification } from '../api/identification';
import type { LegImpedance } from '../api/stability';

/**
 * The leg at the foot (m_f, c_f, k_f) of the newest finished identification, with
 * its standard errors, as the stability analysis takes them; `null` when there is
 * none. The backend's check at session start uses the same one.
 */
export function latestIdentifiedLeg(list: Identification[]): { leg: LegImpedance; std: LegImpedance } | null {
  const done = list
    .filter((i) => i.status === 'done' && i.result?.equivalent)
    .sort((a, b) => (a.created_at < b.created_at ? 1 : a.created_at > b.created_at ? -1 : b.id - a.id));
  const eq = done[0]?.result?.equivalent;
  if (!eq) return null;
  return {
    leg: { mass_kg: eq.mass_kg, damping_N_s_per_m: eq.damping_N_s_per_m, stiffness_N_per_m: eq.stiffness_N_per_m },
    std: {
      mass_kg: eq.std.mass_kg ?? 0,
      damping_N_s_per_m: eq.std.damping_N_s_per_m ?? 0,
      stiffness_N_per_m: eq.std.stiffness_N_per_m ?? 0,
    },
  };
}
