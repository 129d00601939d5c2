import { useEffect, useState } from 'react';
import { errorMessage } from '../../api/client';
import { knee, type DesignResponse } from '../../api/knee';
import type { SessionMode } from '../../api/types';
import { KNEE_LABELS, movementSpeed } from '../../lib/kneeAssist';
import { gain, num, percentOfRatio } from '../../lib/kneeFormat';
import { KNEE_MODE_FIELDS, type KneeFormErrors, type KneeFormField, type KneeFormValues } from '../../lib/kneeSessionForm';
import { parseNumber } from '../../lib/sessionForm';
import { Disclosure } from '../Disclosure';
import { TextField } from '../Field';
import { FeasibleSetDetails, KneeFeasibleSet } from './KneeFeasibleSet';

const FIELDS: Record<KneeFormField, { unit?: string; testId: string; speed?: boolean }> = {
  w_f_rad_s: { unit: 'rad/s', testId: 'field-w_f', speed: true },
  delta: { testId: 'field-delta' },
  alpha: { testId: 'field-alpha' },
  beta_s: { unit: 's', testId: 'field-beta' },
  frequency_rad_s: { unit: 'rad/s', testId: 'field-passive-frequency', speed: true },
  amplitude_deg: { unit: '°', testId: 'field-passive-amplitude' },
  mean_deg: { unit: '°', testId: 'field-passive-mean' },
};

const LEGEND: Record<SessionMode, string> = {
  'active-assisted': 'Assistance designed for this patient (fuzzy OFAC, seed 000)',
  'active-resistive': 'Resistance',
  passive: 'Passive swing: the exoskeleton moves the relaxed knee back and forth',
};

// Wait for typing to pause before asking for a design (about 0.3 s of server work).
const PREVIEW_DELAY_MS = 500;
// The compute pool's first design (its worker starting) can take a while on a busy machine.
const PREVIEW_TIMEOUT_MS = 60_000;

function numberOf(text: string): number | null {
  const r = parseNumber(text);
  return 'value' in r ? r.value : null;
}

/** The hint of a field, with a frequency also as movement speed. */
function hintOf(field: KneeFormField, text: string): string {
  const base = KNEE_LABELS[field].hint;
  if (!FIELDS[field].speed) return base;
  const speed = movementSpeed(numberOf(text));
  return speed ? `${base} Up to ${speed}.` : base;
}

/**
 * Where the designed gains will lie: the design for this device's knee at the typed
 * w_f and δ, each band's feasible set drawn, the numbers behind a disclosure.
 */
function DesignPreview({ deviceId, wf, delta }: { deviceId: string; wf: string; delta: string }) {
  const [design, setDesign] = useState<DesignResponse | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [loading, setLoading] = useState(false);
  const w = numberOf(wf);
  const d = numberOf(delta);
  const usable = w !== null && w > 0 && w <= 40 && d !== null && d > 0 && d < 0.5;

  useEffect(() => {
    setError(null);
    if (!usable || !deviceId) {
      setDesign(null);
      return;
    }
    const ctrl = new AbortController();
    const timer = setTimeout(() => {
      setLoading(true);
      knee
        .design({ device_id: deviceId, w_f_rad_s: w!, delta: d!, n_points: 20 }, ctrl.signal, PREVIEW_TIMEOUT_MS)
        .then((r) => {
          setDesign(r);
          setLoading(false);
        })
        .catch((err: unknown) => {
          if (ctrl.signal.aborted) return;
          setDesign(null);
          setError(errorMessage(err));
          setLoading(false);
        });
    }, PREVIEW_DELAY_MS);
    return () => {
      clearTimeout(timer);
      ctrl.abort();
    };
  }, [deviceId, w, d, usable]);

  if (!deviceId) return null;
  return (
    <div className="knee-design-preview" data-testid="knee-design-preview" data-state={loading ? 'loading' : design ? 'ready' : 'none'}>
      <h3>Where the designed help lies</h3>
      {!usable && <p className="muted">Enter a speed range and a comfort bound below 0.5 to see the design.</p>}
      {usable && loading && !design && <p className="muted">Designing for this patient…</p>}
      {error && (
        <p className="muted" data-testid="knee-design-preview-error">
          No design for these settings: {error}
        </p>
      )}
      {design?.feasible_sets && (
        <>
          <KneeFeasibleSet sets={design.feasible_sets} testId="new-feasible-set" />
          <Disclosure storageKey="knee-new-design-details" title="Engineering details" testId="knee-design-details">
            <p className="chart-note">
              Design range 0–{num(design.w_f_rad_s, 1)} rad/s, δ = {num(design.delta, 3)}; single-band OFAC α ={' '}
              {gain(design.ofac.alpha)}, β = {gain(design.ofac.beta)} s (used until the movement frequency is known);
              assistance ratio fuzzy OFAC {percentOfRatio(design.assistance_ratio.fuzzy_ofac)}, single-band{' '}
              {percentOfRatio(design.assistance_ratio.ofac)}; knee natural frequency{' '}
              {num(design.natural_frequency_rad_s, 2)} rad/s.
            </p>
            <FeasibleSetDetails sets={design.feasible_sets} bands={design.bands} />
          </Disclosure>
        </>
      )}
    </div>
  );
}

/** The knee exoskeleton's settings of the chosen mode (instead of the pneumatic rig's gains). */
export function KneeSettingsFields({
  mode,
  values,
  errors,
  onChange,
  deviceId = '',
}: {
  mode: SessionMode;
  values: KneeFormValues;
  errors: KneeFormErrors;
  onChange: (field: KneeFormField, value: string) => void;
  /** The chosen exoskeleton: its own knee model is what the preview designs for. */
  deviceId?: string;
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
              label={KNEE_LABELS[f].label}
              unit={d.unit}
              name={f}
              inputMode="decimal"
              data-testid={d.testId}
              value={values[f]}
              onChange={(e) => onChange(f, e.target.value)}
              error={errors[f]}
              hint={hintOf(f, values[f])}
            />
          );
        })}
      </div>
      {mode === 'active-assisted' && <DesignPreview deviceId={deviceId} wf={values.w_f_rad_s} delta={values.delta} />}
      <p className="chart-note">
        The server checks the settings against the stability bounds (and, for the passive swing, the patient&apos;s knee
        range) before any motion; a refusal shows its reason above.
      </p>
    </fieldset>
  );
}
