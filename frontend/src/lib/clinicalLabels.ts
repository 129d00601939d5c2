// Settings in a therapist's words: a label, a one-line explanation, and movement
// speed next to a frequency. The symbols stay in the label so engineers and the
// papers still match; the control detail lives behind "Engineering details".

export interface SettingLabel {
  label: string;
  hint: string;
}

/** The pneumatic rig's admittance settings (seed 002) and its trajectory. */
export const RIG_LABELS = {
  K_ad: { label: 'Stiffness K_ad', hint: 'How firmly the rig holds the leg to the planned path.' },
  C_ad: { label: 'Damping C_ad', hint: 'How much the rig resists fast movement.' },
  M_ad: { label: 'Virtual mass M_ad', hint: 'How heavy the movement feels; 0 adds none.' },
  amplitude: { label: 'Movement amplitude', hint: 'How far the foot travels from the middle of the stroke.' },
  frequency: { label: 'Movement frequency', hint: 'How often the leg goes back and forth.' },
} satisfies Record<string, SettingLabel>;

/** A frequency as movement speed: "one cycle every 5.0 s" (null for none or a non-positive one). */
export function cycleEvery(frequencyHz: number | null): string | null {
  if (frequencyHz === null || !Number.isFinite(frequencyHz) || frequencyHz <= 0) return null;
  const period = 1 / frequencyHz;
  return `one cycle every ${period < 10 ? period.toFixed(1) : period.toFixed(0)} s`;
}

/** An angular frequency [rad/s] as movement speed. */
export function cycleEveryRadPerS(omegaRadPerS: number | null): string | null {
  return omegaRadPerS === null ? null : cycleEvery(omegaRadPerS / (2 * Math.PI));
}

/** What the stability margin means at the bedside (1 − ρ of the discrete closed loop). */
export const MARGIN_HINT =
  'How far these settings are from making the rig shake: 0 is the edge, more is safer.';
