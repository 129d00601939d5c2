import { describe, expect, it } from 'vitest';
import type { Anthropometrics, Limits } from '../api/recordTypes';
import { anthroToForm, limitsToForm, validateAnthroForm, validateLimitsForm } from './limitsForm';

const LIMITS: Limits = {
  rom_deg: { hip: [-20, 120], knee: [0, 135], ankle: [-50, 20] },
  max_interaction_force_N: 300,
  max_joint_torque_Nm: 60,
  pain_threshold: 5,
  stroke_m: [-0.1, 0.1],
};

describe('validateLimitsForm', () => {
  it('round-trips stored limits', () => {
    expect(validateLimitsForm(limitsToForm(LIMITS))).toEqual({ errors: {}, limits: LIMITS });
  });

  it('allows min equal to max', () => {
    expect(validateLimitsForm({ ...limitsToForm(LIMITS), knee_min: '30', knee_max: '30' }).limits?.rom_deg.knee).toEqual([30, 30]);
  });

  it('reports min above max on the max field', () => {
    const { errors, limits } = validateLimitsForm({ ...limitsToForm(LIMITS), hip_min: '100', hip_max: '90' });
    expect(limits).toBeNull();
    expect(errors).toEqual({ hip_max: 'Must not be below the minimum' });
  });

  it('checks the stroke against the device and its order', () => {
    const v = limitsToForm(LIMITS);
    expect(validateLimitsForm({ ...v, stroke_min: '-0.13' }).errors.stroke_min).toBe('Must be between -0.125 and 0.125 m');
    expect(validateLimitsForm({ ...v, stroke_min: '0.05', stroke_max: '0.01' }).errors).toEqual({
      stroke_max: 'Must not be below the minimum',
    });
    expect(validateLimitsForm({ ...v, stroke_min: '-0.125', stroke_max: '0.125' }).limits?.stroke_m).toEqual([-0.125, 0.125]);
  });

  it('checks pain, force and torque', () => {
    const v = limitsToForm(LIMITS);
    expect(validateLimitsForm({ ...v, pain_threshold: '11' }).errors.pain_threshold).toMatch(/between 0 and 10/);
    expect(validateLimitsForm({ ...v, pain_threshold: '0' }).errors).toEqual({});
    expect(validateLimitsForm({ ...v, max_force: '0' }).errors.max_force).toBe('Must be more than 0');
    expect(validateLimitsForm({ ...v, max_torque: '' }).errors.max_torque).toBe('Required');
    expect(validateLimitsForm({ ...v, max_force: '1100.5' }).errors.max_force).toBe('At most 1100 N (device limit)');
    expect(validateLimitsForm({ ...v, max_torque: '151' }).errors.max_torque).toBe('At most 150 N·m (device limit)');
  });

  it('does not compare a pair when one side is unreadable', () => {
    expect(validateLimitsForm({ ...limitsToForm(LIMITS), ankle_min: 'x', ankle_max: '-90' }).errors).toEqual({
      ankle_min: 'Enter a number',
    });
  });

  it('rejects angles beyond ±180°', () => {
    expect(validateLimitsForm({ ...limitsToForm(LIMITS), knee_max: '181' }).errors.knee_max).toMatch(/-180 and 180/);
  });
});

describe('validateAnthroForm', () => {
  const A: Anthropometrics = {
    source: 'Winter 2009',
    segments: {
      thigh: { length_m: 0.41, mass_kg: 7, com_ratio: 0.433 },
      shank: { length_m: 0.42, mass_kg: 3.3, com_ratio: 0.433 },
      foot: { length_m: 0.26, mass_kg: 1, com_ratio: 0.5 },
    },
  };
  it('round-trips', () => {
    expect(validateAnthroForm(anthroToForm(A))).toEqual({ errors: {}, segments: A.segments });
  });
  it('marks each bad cell', () => {
    const { errors, segments } = validateAnthroForm({
      ...anthroToForm(A),
      'thigh.com_ratio': '1',
      'foot.mass_kg': '-1',
      'shank.length_m': '',
    });
    expect(segments).toBeNull();
    expect(Object.keys(errors).sort()).toEqual(['foot.mass_kg', 'shank.length_m', 'thigh.com_ratio']);
  });
});
