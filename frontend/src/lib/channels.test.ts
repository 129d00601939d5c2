import { describe, expect, it } from 'vitest';
import { bandIndex, channelInfo, chartsFor, groupCharts, liveLabel, toDisplayValue } from './channels';

describe('channelInfo', () => {
  it('reads the unit from the suffix, torque before position and rates before angles', () => {
    expect(channelInfo('x_m')).toMatchObject({ group: 'position', unit: 'mm', factor: 1000 });
    expect(channelInfo('force_N')).toMatchObject({ group: 'force', unit: 'N' });
    expect(channelInfo('sea_torque_N_m')).toMatchObject({ group: 'torque', unit: 'N·m', factor: 1 });
    expect(channelInfo('tau_patient_knee_Nm')).toMatchObject({ group: 'torque', unit: 'N·m' });
    expect(channelInfo('theta_hip_rad')).toMatchObject({ group: 'angle', unit: '°' });
    expect(channelInfo('knee_velocity_rad_s')).toMatchObject({ group: 'angular_velocity', unit: '°/s' });
    expect(channelInfo('omega_hat_rad_s')).toMatchObject({ group: 'frequency', unit: 'rad/s', factor: 1 });
    expect(channelInfo('alpha')).toMatchObject({ group: 'gain', unit: '' });
    expect(channelInfo('beta_s')).toMatchObject({ group: 'gain', unit: 's' });
    expect(channelInfo('f1_N')).toMatchObject({ group: 'force' });
    expect(channelInfo('p1_Pa')).toMatchObject({ group: 'pressure', unit: 'bar', factor: 1e-5 });
    expect(channelInfo('stalled')).toMatchObject({ group: 'other' });
  });

  it('converts for display: radians to degrees, metres to mm, gaps to null', () => {
    expect(toDisplayValue(Math.PI / 2, channelInfo('knee_angle_rad'))).toBeCloseTo(90);
    expect(toDisplayValue(0.012, channelInfo('x_c_m'))).toBeCloseTo(12);
    expect(toDisplayValue(Number.NaN, channelInfo('x_m'))).toBeNull();
    expect(toDisplayValue(undefined, channelInfo('x_m'))).toBeNull();
  });

  it('labels channels without their unit suffix', () => {
    expect(liveLabel('muscle_torque_N_m')).toBe('muscle torque');
    expect(liveLabel('theta_hip_rad')).toBe('theta hip');
    expect(liveLabel('tau_patient_knee_Nm')).toBe('tau patient knee');
    expect(liveLabel('f1_N')).toBe('f1');
  });
});

describe('groupCharts (the fallback, e.g. the cable robot)', () => {
  it('makes one chart per unit group in page order, skipping time', () => {
    const charts = groupCharts(['t_s', 'f1_N', 'theta_hip_rad', 'tau_patient_knee_Nm', 'theta_knee_rad', 'f2_N']);
    expect(charts.map((c) => c.id)).toEqual(['angle', 'torque', 'force']);
    expect(charts[0]!.series.map((s) => s.channel)).toEqual(['theta_hip_rad', 'theta_knee_rad']);
    expect(charts[0]!.left).toEqual({ label: 'Joint angles [°]', unit: '°' });
    expect(charts[2]!.series.map((s) => s.channel)).toEqual(['f1_N', 'f2_N']);
    // lines of one chart differ by dash too
    expect(charts[2]!.series[0]!.dash).toBeUndefined();
    expect(charts[2]!.series[1]!.dash).toBeDefined();
    expect(charts.every((c) => c.right === undefined)).toBe(true);
  });

  it('puts a second unit of a group on the right axis', () => {
    const [gains] = groupCharts(['t_s', 'alpha', 'beta_s']);
    expect(gains!.series.map((s) => s.scale)).toEqual(['y', 'y2']);
    expect(gains!.right).toEqual({ label: 'Gains [s]', unit: 's' });
  });
});

describe('chartsFor', () => {
  const KNEE = ['t_s', 'knee_angle_rad', 'knee_reference_rad', 'muscle_torque_N_m', 'sea_torque_N_m', 'motor_torque_N_m',
    'alpha', 'beta_s', 'omega_hat_rad_s'];

  it('gives the knee exoskeleton its own layout', () => {
    const charts = chartsFor('knee_exo', KNEE);
    expect(charts.map((c) => c.id)).toEqual(['knee', 'torque', 'gains', 'frequency']);
    expect(charts[0]!.series.map((s) => s.channel)).toEqual(['knee_angle_rad', 'knee_reference_rad']);
    expect(charts[1]!.series.find((s) => s.channel === 'motor_torque_N_m')!.scale).toBe('y2');
  });

  it('leaves out what is not sent and charts what the layout does not name', () => {
    const charts = chartsFor('knee_exo', ['t_s', 'knee_angle_rad', 'alpha', 'spring_deflection_m']);
    expect(charts.map((c) => c.id)).toEqual(['knee', 'gains', 'more-position']);
    expect(charts[1]!.right).toBeUndefined();
  });

  it('gives the cable robot a layout per joint, its tensions and its opposition share', () => {
    const CABLE = ['t_s', 'theta_hip_rad', 'theta_knee_rad', 'theta_d_hip_rad', 'theta_d_knee_rad', 'tau_patient_hip_Nm',
      'tau_patient_knee_Nm', 'tau_cable_hip_Nm', 'tau_cable_knee_Nm', 'tau_d_hip_Nm', 'tau_d_knee_Nm', 'f1_N', 'f2_N',
      'f3_N', 'f4_N', 'sign_product_hip', 'sign_product_knee', 'opposition_share'];
    const charts = chartsFor('cable', CABLE);
    expect(charts.map((c) => c.id)).toEqual(['hip-angle', 'hip-torque', 'knee-angle', 'knee-torque', 'forces', 'opposition',
      'more-other']);
    expect(charts[3]!.series.map((s) => s.label)).toEqual(['patient (estimated)', 'cables', 'commanded']);
    expect(charts[4]!.series).toHaveLength(4);
  });

  it('falls back to grouping for other kinds', () => {
    expect(chartsFor('treadmill', ['t_s', 'f1_N']).map((c) => c.id)).toEqual(['force']);
  });
});

describe('bandIndex', () => {
  const bands = [
    { w_lo_rad_s: 0, w_hi_rad_s: 3.73 },
    { w_lo_rad_s: 3.73, w_hi_rad_s: 3.99 },
    { w_lo_rad_s: 3.99, w_hi_rad_s: 10 },
  ];
  it('finds the band; an inner edge belongs to the upper band, w_f to the last', () => {
    expect(bandIndex(bands, 1)).toBe(0);
    expect(bandIndex(bands, 3.73)).toBe(1);
    expect(bandIndex(bands, 3.8)).toBe(1);
    expect(bandIndex(bands, 10)).toBe(2);
    expect(bandIndex(bands, 12)).toBe(-1);
    expect(bandIndex(bands, null)).toBe(-1);
    expect(bandIndex(bands, Number.NaN)).toBe(-1);
  });
});
