import { describe, expect, it } from 'vitest';
import { DEFAULT_CABLE_FORM, validateCableForm } from './cableSessionForm';

describe('validateCableForm', () => {
  it('sends the mode’s settings with the server’s defaults, and no range when it is left blank', () => {
    expect(validateCableForm('cable-1', 'active-resistive', DEFAULT_CABLE_FORM).request).toEqual({
      device_id: 'cable-1',
      mode: 'active-resistive',
      resist: {
        alpha: 0.8,
        K_tau: 0.8,
        N_d: 2,
        M_d_Nms2_per_rad: 1,
        C_d_Nms_per_rad: 12,
        K_d_Nm_per_rad: 25,
        f_min_N: 0.1,
        f_max_N: 100,
        df_max_N: 2,
      },
    });
    const passive = validateCableForm('cable-1', 'passive', { ...DEFAULT_CABLE_FORM, alpha: 'ignored' }).request?.resist;
    expect(passive).not.toHaveProperty('alpha');
    expect(passive).not.toHaveProperty('N_d');
    const assisted = validateCableForm('cable-1', 'active-assisted', DEFAULT_CABLE_FORM).request?.resist;
    expect(assisted).not.toHaveProperty('N_d');
    expect(assisted?.alpha).toBe(0.8);
  });

  it('takes a range of motion when both ends are given, in degrees', () => {
    const r = validateCableForm('cable-1', 'active-resistive', {
      ...DEFAULT_CABLE_FORM,
      hip_lo_deg: '0',
      hip_hi_deg: '60',
      knee_lo_deg: '5',
      knee_hi_deg: '90',
    });
    expect(r.request?.resist?.hip_rom_deg).toEqual([0, 60]);
    expect(r.request?.resist?.knee_rom_deg).toEqual([5, 90]);
  });

  it('names what is wrong, per field, with the server’s bounds', () => {
    const r = validateCableForm('', 'active-resistive', {
      ...DEFAULT_CABLE_FORM,
      alpha: '1.5',
      N_d: '2.5',
      C_d: '0',
      f_min_N: '50',
      f_max_N: '40',
      knee_lo_deg: '10',
    });
    expect(r.request).toBeNull();
    expect(r.errors).toEqual({
      device_id: 'Choose a device',
      alpha: 'Must be between 0 and 1',
      N_d: 'Must be a whole number of samples from 1 to 50',
      C_d: 'Must be more than 0 and at most 1000 N·m·s/rad',
      f_max_N: 'Must be above the minimum tension',
      knee_hi_deg: 'Give both ends of the range, or neither (the patient’s range)',
    });
    expect(
      validateCableForm('cable-1', 'passive', { ...DEFAULT_CABLE_FORM, hip_lo_deg: '40', hip_hi_deg: '10' }).errors,
    ).toEqual({ hip_hi_deg: 'Must be above the low end' });
  });
});
