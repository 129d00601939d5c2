import { describe, expect, it } from 'vitest';
import type { CableCalibration, CalibrationSeries } from '../api/calibration';
import { cableDevices, currentCalibration, formatTorqueNm, jointSeries, progressText } from './calibration';

const row = (id: number, status: CableCalibration['status']): CableCalibration => ({
  id, patient_id: 1, created_by: 2, created_at: '2026-12-13T10:00:00Z', finished_at: null, device_id: 'cable-1',
  session_id: 's', status, error: null, held_out_rms_Nm: null, relax: null, result: null,
});

describe('calibration helpers', () => {
  it('takes the newest successful calibration as the current one', () => {
    expect(currentCalibration([row(5, 'failed'), row(4, 'done'), row(3, 'done')])?.id).toBe(4);
    expect(currentCalibration([row(5, 'running'), row(4, 'failed')])).toBeNull();
  });

  it('formats small and large torques with their unit', () => {
    expect(formatTorqueNm(0.0246)).toBe('0.025 N·m');
    expect(formatTorqueNm(6.8e-16)).toBe('0.000 N·m');
    expect(formatTorqueNm(-1e-9)).toBe('0.000 N·m');
    expect(formatTorqueNm(0)).toBe('0.000 N·m');
    expect(formatTorqueNm(12.345)).toBe('12.35 N·m');
    expect(formatTorqueNm(null)).toBe('—');
  });

  it('says what the run is doing', () => {
    expect(progressText(null)).toBe('Starting');
    expect(progressText({ stage: 'moving', t_s: 7.25, fraction: 0.36, duration_s: 20, session_id: 's' })).toBe(
      'Moving the leg: 7.3 s of 20 s',
    );
    expect(progressText({ stage: 'fitting', t_s: 20, fraction: 1, duration_s: 20, session_id: 's' })).toMatch(/Fitting/);
  });

  it('picks a joint of the series', () => {
    const s: CalibrationSeries = {
      t_s: [0, 1], tau_m_measured_hip_Nm: [1, 2], tau_m_measured_knee_Nm: [3, 4], tau_m_fit_hip_Nm: [5, 6],
      tau_m_fit_knee_Nm: [7, 8], theta_hip_rad: [0, 0], theta_knee_rad: [0, 0], stride: 4,
    };
    expect(jointSeries(s, 'knee')).toEqual({ x: [0, 1], measured: [3, 4], fitted: [7, 8] });
    expect(jointSeries(s, 'hip').fitted).toEqual([5, 6]);
  });

  it('lists online cable robots only', () => {
    const devices = [
      { id: 'rig-1', kind: 'pneumatic', online: true },
      { id: 'cable-2', kind: 'cable', online: true },
      { id: 'cable-3', kind: 'cable', online: false },
      { id: 'cable-1', kind: 'cable', online: true },
    ];
    expect(cableDevices(devices).map((d) => d.id)).toEqual(['cable-1', 'cable-2']);
  });
});
