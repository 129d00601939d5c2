import { describe, expect, it } from 'vitest';
import { DEFAULT_DESIGN_FORM, validateDesignForm } from './designForm';
import { DEFAULT_KNEE_FORM, validateKneeForm } from './kneeSessionForm';

describe('validateKneeForm', () => {
  it('sends only the mode’s settings, angles in radians', () => {
    expect(validateKneeForm('exo-1', 'active-assisted', DEFAULT_KNEE_FORM).request).toEqual({
      device_id: 'exo-1',
      mode: 'active-assisted',
      assist: { w_f_rad_s: 10, delta: 0.3 },
    });
    expect(validateKneeForm('exo-1', 'active-resistive', { ...DEFAULT_KNEE_FORM, beta_s: '-0,02' }).request?.assist).toEqual({
      alpha: 0.9,
      beta_s: -0.02,
    });
    const passive = validateKneeForm('exo-1', 'passive', { ...DEFAULT_KNEE_FORM, amplitude_deg: '30', mean_deg: '45' });
    expect(passive.request?.assist?.amplitude_rad).toBeCloseTo(Math.PI / 6);
    expect(passive.request?.assist?.mean_rad).toBeCloseTo(Math.PI / 4);
    expect(passive.request?.assist?.frequency_rad_s).toBe(1);
  });

  it('names what is wrong, per field of the mode only', () => {
    const r = validateKneeForm('', 'active-assisted', { ...DEFAULT_KNEE_FORM, delta: '1.2', w_f_rad_s: '', alpha: 'x' });
    expect(r.request).toBeNull();
    expect(r.errors).toEqual({ device_id: 'Choose a device', delta: 'Must be more than 0 and less than 1', w_f_rad_s: 'Required' });
    expect(validateKneeForm('exo-1', 'passive', { ...DEFAULT_KNEE_FORM, amplitude_deg: '90' }).errors.amplitude_deg).toMatch(
      /between 0 and 69°/,
    );
  });
});

describe('validateDesignForm', () => {
  it('turns Table 2 into the request', () => {
    expect(validateDesignForm(DEFAULT_DESIGN_FORM).request).toEqual({
      I_h_kg_m2: 3.38,
      B_h_N_m_s_per_rad: 3.5,
      K_h_N_m_per_rad: 54.7,
      K_s_N_m_per_rad: 1905,
      B_s_N_m_s_per_rad: 9.47,
      w_f_rad_s: 10,
      delta: 0.3,
    });
  });
  it('refuses what the design cannot take', () => {
    const r = validateDesignForm({ ...DEFAULT_DESIGN_FORM, I_h: '0', B_h: '-1', delta: '0.5' });
    expect(r.request).toBeNull();
    expect(Object.keys(r.errors).sort()).toEqual(['B_h', 'I_h', 'delta']);
  });
});
