import { Link } from 'react-router-dom';
import type { SessionMode } from '../../api/types';
import type { CableCalibration } from '../../api/calibration';
import type { Limits } from '../../api/recordTypes';
import { CABLE_MODE_FIELDS, type CableFormErrors, type CableFormField, type CableFormValues } from '../../lib/cableSessionForm';
import { formatTorqueNm } from '../../lib/calibration';
import { TextField } from '../Field';
import { StatusBadge } from '../StatusBadge';

const FIELDS: Record<CableFormField, { label: string; unit?: string; hint?: string }> = {
  alpha: { label: 'Torque share α', hint: '1: oppose (or help) the patient’s torque only; 0: hold the path only (eq. 41).' },
  K_tau: { label: 'Torque gain K_τ', hint: 'How strongly the robot answers the patient’s torque.' },
  N_d: { label: 'Delay N_d', unit: 'samples', hint: 'How far behind the patient the resisted path lags (eq. 23).' },
  M_d: { label: 'Inertia M_d', unit: 'N·m·s²/rad', hint: 'How heavy the leg feels.' },
  C_d: { label: 'Damping C_d', unit: 'N·m·s/rad', hint: 'How much the robot brakes fast movements.' },
  K_d: { label: 'Stiffness K_d', unit: 'N·m/rad', hint: 'How firmly the robot holds the path.' },
  f_min_N: { label: 'Least cable tension', unit: 'N', hint: 'Keeps the cables taut.' },
  f_max_N: { label: 'Most cable tension', unit: 'N', hint: 'Lowered to the robot’s and the patient’s limits.' },
  df_max_N: { label: 'Largest tension step per sample', unit: 'N' },
  hip_lo_deg: { label: 'Hip flexion from', unit: '°' },
  hip_hi_deg: { label: 'Hip flexion to', unit: '°' },
  knee_lo_deg: { label: 'Knee flexion from', unit: '°' },
  knee_hi_deg: { label: 'Knee flexion to', unit: '°' },
};

const GROUPS: { title: string; fields: CableFormField[] }[] = [
  { title: 'Resistance', fields: ['alpha', 'K_tau', 'N_d'] },
  { title: 'Impedance (both joints)', fields: ['M_d', 'C_d', 'K_d'] },
  { title: 'Cable forces', fields: ['f_min_N', 'f_max_N', 'df_max_N'] },
  { title: 'Range of motion (blank: the patient’s)', fields: ['hip_lo_deg', 'hip_hi_deg', 'knee_lo_deg', 'knee_hi_deg'] },
];

const LEGEND: Record<SessionMode, string> = {
  'active-resistive': 'Resisted training (seed 001, eq. 41)',
  'active-assisted': 'Assisted training (seed 001)',
  passive: 'Passive: the robot moves the leg along eq. 43’s path',
};

/** The patient's ranges as placeholders: what a blank range field means. */
function placeholder(field: CableFormField, limits: Limits | null): string | undefined {
  if (!limits) return undefined;
  const [joint, end] = field.split('_') as ['hip' | 'knee', 'lo' | 'hi'];
  const r = limits.rom_deg[joint];
  return r ? String(end === 'lo' ? r[0] : r[1]) : undefined;
}

/** Whether the patient's τm is calibrated, with the way to do it first. */
export function CableCalibrationState({
  patientId,
  mode,
  current,
  loaded,
}: {
  patientId: number | null;
  mode: SessionMode;
  current: CableCalibration | null;
  loaded: boolean;
}) {
  const profile = patientId !== null ? <Link to={`/patients/${patientId}`}>calibrate on the patient’s profile</Link> : null;
  if (!loaded) return <p className="muted" data-testid="cable-calibration-state">Looking up the patient’s calibration…</p>;
  if (current) {
    const rms = current.held_out_rms_Nm;
    return (
      <p data-testid="cable-calibration-state">
        <StatusBadge tone="ok" label={`τm calibration #${current.id}`} />{' '}
        <span className="muted">
          the patient’s own torque is estimated as τ̂ − τ̂m (eq. 18)
          {rms ? `; held-out error hip ${formatTorqueNm(rms.hip)}, knee ${formatTorqueNm(rms.knee)}` : ''}
        </span>
      </p>
    );
  }
  return (
    <p data-testid="cable-calibration-state">
      <StatusBadge tone={mode === 'passive' ? 'neutral' : 'warning'} label="not calibrated" />{' '}
      <span className="muted">
        {mode === 'passive'
          ? 'a passive session does not need it'
          : 'τ̂m = 0: the estimated patient torque includes the joints’ own stiffness'}
        {profile && <>; {profile} first</>}
      </span>
    </p>
  );
}

/** The cable robot's settings of the chosen mode (instead of the pneumatic rig's gains). */
export function CableSettingsFields({
  mode,
  values,
  errors,
  limits,
  onChange,
}: {
  mode: SessionMode;
  values: CableFormValues;
  errors: CableFormErrors;
  limits: Limits | null;
  onChange: (field: CableFormField, value: string) => void;
}) {
  const used = new Set(CABLE_MODE_FIELDS[mode]);
  return (
    <fieldset data-testid="cable-settings">
      <legend>{LEGEND[mode]}</legend>
      {GROUPS.map((g) => {
        const fields = g.fields.filter((f) => used.has(f));
        if (fields.length === 0) return null;
        return (
          <div key={g.title}>
            <h3 className="fieldset-subtitle">{g.title}</h3>
            <div className="form-row form-row-wrap">
              {fields.map((f) => {
                const d = FIELDS[f];
                return (
                  <TextField
                    key={f}
                    label={d.label}
                    unit={d.unit}
                    name={f}
                    inputMode="decimal"
                    data-testid={`field-cable-${f}`}
                    value={values[f]}
                    placeholder={placeholder(f, limits)}
                    onChange={(e) => onChange(f, e.target.value)}
                    error={errors[f]}
                    hint={d.hint}
                  />
                );
              })}
            </div>
          </div>
        );
      })}
      <p className="chart-note">
        The server narrows the tensions to the robot’s and the patient’s limits and checks the gains, the cable geometry
        over the range of motion and the path before any motion; a refusal shows its reason above.
      </p>
    </fieldset>
  );
}
