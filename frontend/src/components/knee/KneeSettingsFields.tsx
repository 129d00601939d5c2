import type { SessionMode } from '../../api/types';
import { KNEE_MODE_FIELDS, type KneeFormErrors, type KneeFormField, type KneeFormValues } from '../../lib/kneeSessionForm';
import { TextField } from '../Field';

const FIELDS: Record<KneeFormField, { label: string; unit?: string; testId: string; hint?: string }> = {
  w_f_rad_s: {
    label: 'w_f top of the design range',
    unit: 'rad/s',
    testId: 'field-w_f',
    hint: 'Fuzzy OFAC is designed for this patient over [0, w_f] at the start.',
  },
  delta: { label: 'δ comfort bound', testId: 'field-delta', hint: 'Largest relative change of the phase lag (eq. 36).' },
  alpha: { label: 'α', testId: 'field-alpha', hint: 'x_md = α x_h + β ẋ_h; α ≤ 1 resists.' },
  beta_s: { label: 'β', unit: 's', testId: 'field-beta', hint: 'β ≤ 0 adds damping.' },
  frequency_rad_s: { label: 'Frequency', unit: 'rad/s', testId: 'field-passive-frequency' },
  amplitude_deg: { label: 'Amplitude', unit: '°', testId: 'field-passive-amplitude' },
  mean_deg: { label: 'Mean knee angle', unit: '°', testId: 'field-passive-mean', hint: '0° is the straight knee; flexion positive.' },
};

const LEGEND: Record<SessionMode, string> = {
  'active-assisted': 'Fuzzy OFAC assistance (seed 000)',
  'active-resistive': 'Resistance gains',
  passive: 'Passive swing: knee = mean + amplitude · sin(frequency · t)',
};

/** The knee exoskeleton's settings of the chosen mode (instead of the pneumatic rig's gains). */
export function KneeSettingsFields({
  mode,
  values,
  errors,
  onChange,
}: {
  mode: SessionMode;
  values: KneeFormValues;
  errors: KneeFormErrors;
  onChange: (field: KneeFormField, value: string) => void;
}) {
  return (
    <fieldset data-testid="knee-settings">
      <legend>{LEGEND[mode]}</legend>
      <div className="form-row">
        {KNEE_MODE_FIELDS[mode].map((f) => {
          const d = FIELDS[f];
          return (
            <TextField
              key={f}
              label={d.label}
              unit={d.unit}
              name={f}
              inputMode="decimal"
              data-testid={d.testId}
              value={values[f]}
              onChange={(e) => onChange(f, e.target.value)}
              error={errors[f]}
              hint={d.hint}
            />
          );
        })}
      </div>
      <p className="chart-note">
        The server checks the settings against the stability bounds (and, for the passive swing, the patient&apos;s knee
        range) before any motion; a refusal shows its reason above.
      </p>
    </fieldset>
  );
}
