import { describe, expect, it } from 'vitest';
import type { EmgReference, ReferenceProgress } from '../api/emgReference';
import {
  compareRowsPctMvc,
  cueText,
  currentReference,
  isMvc,
  kneeDevices,
  microvolts,
  pctMvc,
  referenceMuscles,
} from './emgReference';

const row = (id: number, status: EmgReference['status']): EmgReference => ({
  id,
  patient_id: 1,
  created_by: 2,
  created_at: '2026-12-15T10:00:00Z',
  finished_at: status === 'running' ? null : '2026-12-15T10:00:10Z',
  device_id: 'exo-1',
  session_id: `s${id}`,
  status,
  error: status === 'failed' ? 'stopped' : null,
  mvc_V: status === 'done' ? { vastus_lateralis: 4.6e-4, rectus_femoris: 1.7e-4 } : null,
  mvc_rms_V: null,
  result: null,
});

const progress = (stage: ReferenceProgress['stage'], t_s: number): ReferenceProgress => ({
  stage,
  t_s,
  fraction: t_s / 8,
  duration_s: 8,
  session_id: 's',
  onset_s: 3,
  hold_s: 4,
  ramp_s: 0.5,
});

describe('EMG reference card', () => {
  it('uses the newest done reference (the list is newest first)', () => {
    expect(currentReference([row(4, 'running'), row(3, 'failed'), row(2, 'done'), row(1, 'done')])?.id).toBe(2);
    expect(currentReference([row(3, 'failed')])).toBeNull();
  });

  it('offers online knee exoskeletons, idle ones first', () => {
    const d = (id: string, kind: string, online = true, busy: string | null = null) => ({ id, kind, online, busy_session_id: busy });
    const out = kneeDevices([d('exo-2', 'knee_exo'), d('rig-1', 'pneumatic'), d('exo-0', 'knee_exo', true, 's1'), d('exo-1', 'knee_exo', false)]);
    expect(out.map((x) => x.id)).toEqual(['exo-2', 'exo-0']);
  });

  it('shows volts in µV and %MVC, a dash when missing', () => {
    expect(microvolts(4.606e-4)).toBe('460.6');
    expect(microvolts(null)).toBe('—');
    expect(pctMvc(17.06)).toBe('17');
    expect(pctMvc(17.06, 1)).toBe('17.1');
    expect(pctMvc(undefined)).toBe('—');
    expect(pctMvc(Number.NaN)).toBe('—');
  });

  it('cues rest, push and rest from the progress', () => {
    expect(cueText(null)).toMatch(/Starting/);
    expect(cueText(progress('rest', 1.2))).toBe('Relax: push in 2 s');
    expect(cueText(progress('contract', 4.0))).toMatch(/^PUSH .* \(3 s\)$/);
    expect(cueText(progress('relax', 7.5))).toBe('Relax');
    expect(cueText(progress('computing', 8))).toMatch(/Computing/);
  });

  it('orders the muscles as the paper does', () => {
    expect(referenceMuscles({ vastus_lateralis: 1, other: 2, rectus_femoris: 3 })).toEqual(['rectus_femoris', 'vastus_lateralis', 'other']);
    expect(referenceMuscles(null)).toEqual([]);
  });
});

describe('EMG in %MVC', () => {
  it('knows a normalised answer by its reference', () => {
    const ref = { id: 1, recorded_at: null, session_id: null, mvc_V: {}, mvc_rms_V: {} };
    expect(isMvc({ normalisation: 'mvc', reference: ref })).toBe(true);
    expect(isMvc({ normalisation: 'none', reference: null })).toBe(false);
    expect(isMvc({})).toBe(false);
    expect(isMvc(null)).toBe(false);
  });

  it('lists the comparison in %MVC per channel and quantity', () => {
    const rows = compareRowsPctMvc(
      [{ channel: 'vastus_lateralis', unassisted_rms_pct_mvc: 20.04, assisted_rms_pct_mvc: 15.0, assisted_peak_envelope_pct_mvc: null }],
      (c) => c.toUpperCase(),
    );
    expect(rows).toHaveLength(3);
    expect(rows[0]).toEqual({ channel: 'VASTUS_LATERALIS', metric: 'RMS', unassisted: '20.0', assisted: '15.0' });
    expect(rows[1]).toEqual({ channel: 'VASTUS_LATERALIS', metric: 'peak envelope', unassisted: '—', assisted: '—' });
  });
});
