import { describe, expect, it } from 'vitest';
import { ApiError } from '../api/client';
import type { DeviceQuality, Identification, RunProgress } from '../api/identification';
import type { Device } from '../api/types';
import {
  anglesOf,
  anglesText,
  failedRecordIndex,
  fitPercentText,
  formatAngle,
  identificationRigs,
  millimetres,
  moveItem,
  offersIdentification,
  overallPercent,
  parseDeviceRunForm,
  rigOptionLabel,
  runErrorMessage,
  runSessionIds,
  runStatusText,
  runSteps,
  setLegText,
  sourceLabel,
  stepStateText,
  suggestionText,
  TABLE1,
} from './deviceRun';

function device(id: string, over: Partial<Device> = {}, setup: string[] | null = ['admittance', 'identification']): Device {
  return {
    id, kind: 'pneumatic', online: true, site: 's', period_s: 0.016, busy_session_id: null,
    info: setup ? { config: { setup }, setup: { name: 'admittance' } } : {}, ...over,
  };
}

const quality = (configuration: string, fit_percent: number | null, session_id?: string): DeviceQuality => ({
  configuration, fit_percent, simulation_rms_m: 5.4e-5, rms_residual_m: 5.1e-5, validation_rms_m: 6.1e-5, n_samples: 5830,
  ...(session_id ? { session_id } : {}),
});

function row(over: Partial<Identification>, progress?: Partial<RunProgress>): Identification {
  return {
    id: 7, patient_id: 1, created_by: 2, created_at: '2026-01-01T10:00:00Z', finished_at: null, source: 'device',
    status: 'running', error: null, configurations: ['2', '3'], result: null, session_ids: [],
    progress: progress
      ? { record: 1, records: 2, configuration: '2', stage: 'setting-up', fraction: 0, overall: 0, live: null, ...progress }
      : null,
    ...over,
  };
}

describe('angles', () => {
  it('formats degrees with a true minus sign', () => {
    expect(formatAngle(-90)).toBe('−90°');
    expect(formatAngle(5)).toBe('5°');
    expect(formatAngle(82.5)).toBe('82.5°');
    expect(formatAngle(-0.04)).toBe('0°');
    expect(formatAngle(Number.NaN)).toBe('—');
  });
  it('says how to set the leg for a configuration of Table 1', () => {
    expect(setLegText(TABLE1['2'])).toBe('Set the leg to θ1 = 90°, θ2 = 50°, θ3 = −90°');
    expect(anglesText(TABLE1['4'])).toBe('θ1 = 75°, θ2 = 10°, θ3 = −82°');
  });
  it('knows the angles of Table 1 and of custom configurations', () => {
    expect(anglesOf('1')).toEqual([110, 5, -100]);
    expect(anglesOf('3')).toEqual([100, 5, -110]);
    expect(anglesOf('custom:95,20,-95')).toEqual([95, 20, -95]);
    expect(anglesOf('7')).toBeNull();
  });
});

describe('rigs', () => {
  it('offers only online pneumatic rigs with the identification set-up, idle first', () => {
    const list = [
      device('rig-2', { busy_session_id: 'abc' }),
      device('exo-1', { kind: 'knee_exo' }),
      device('rig-off', { online: false }),
      device('rig-old', {}, ['admittance']),
      device('rig-bare', {}, null),
      device('rig-1'),
    ];
    expect(identificationRigs(list).map((d) => d.id)).toEqual(['rig-1', 'rig-2']);
    expect(offersIdentification(device('exo', { kind: 'knee_exo' }))).toBe(false);
  });
  it('labels a rig with what matters for the choice', () => {
    const sim = device('rig-1', { busy_session_id: 'abc', info: { simulated: true, config: { setup: ['identification'] } } });
    expect(rigOptionLabel(sim)).toBe('rig-1 (simulated, busy)');
    expect(rigOptionLabel(device('rig-2'))).toBe('rig-2');
  });
});

describe('the form', () => {
  const form = { deviceId: 'rig-1', order: ['2', '1', '3', '4'], checked: new Set(['3', '2']), duration: '5', gain: '10' };
  it('sends the checked configurations in the order shown', () => {
    expect(parseDeviceRunForm(form)).toEqual({
      ok: true, value: { device_id: 'rig-1', configurations: [2, 3], duration_s: 5, force_gain: 10 },
    });
  });
  it('refuses what the server would, one message per field', () => {
    const bad = parseDeviceRunForm({ ...form, deviceId: '', checked: new Set(), duration: '61', gain: 'x' });
    expect(bad).toEqual({
      ok: false,
      errors: {
        device: 'choose a rig', configurations: 'choose at least one configuration',
        duration: 'between 5 and 60 s (the paper records 20 s)', gain: 'enter a number',
      },
    });
    const low = parseDeviceRunForm({ ...form, duration: '4.9', gain: '51' });
    expect(low.ok ? null : low.errors).toEqual({ duration: 'between 5 and 60 s (the paper records 20 s)', gain: 'between 0 and 50' });
    expect(parseDeviceRunForm({ ...form, duration: '7,5' }).ok).toBe(true);
  });
  it('moves a configuration up or down, never out of the list', () => {
    expect(moveItem(['1', '2', '3', '4'], 2, -1)).toEqual(['1', '3', '2', '4']);
    expect(moveItem(['1', '2', '3', '4'], 0, -1)).toEqual(['1', '2', '3', '4']);
    expect(moveItem(['1', '2', '3', '4'], 3, 1)).toEqual(['1', '2', '3', '4']);
  });
});

describe('server messages', () => {
  it('shows a 409 / 404 detail as it is', () => {
    const err = new ApiError(409, 'x', null, { detail: "device 'exo-1': device is a 'knee_exo' device, not a pneumatic rig" });
    expect(runErrorMessage(err)).toBe("device 'exo-1': device is a 'knee_exo' device, not a pneumatic rig");
  });
  it('shows the backend 422 messages whole, and names the fields of pydantic 422s', () => {
    const gain = new ApiError(422, 'x', null, {
      detail: [{ loc: [], msg: "configuration 2: force gain kp = 40 is outside the force loop's stable region on this leg. Nearest stable gain: kp = 23.9.", type: 'value_error' }],
    });
    expect(runErrorMessage(gain)).toBe(
      "configuration 2: force gain kp = 40 is outside the force loop's stable region on this leg. Nearest stable gain: kp = 23.9.");
    const both = new ApiError(422, 'x', null, {
      detail: [
        { loc: ['body', 'duration_s'], msg: 'Input should be greater than or equal to 5' },
        { loc: ['body', 'configurations', 0], msg: 'Value error, bad' },
      ],
    });
    expect(runErrorMessage(both)).toBe(
      'Duration per configuration [s]: Input should be greater than or equal to 5\nConfigurations → 0: bad');
  });
  it('falls back to the error text', () => {
    expect(runErrorMessage(new ApiError(0, 'Cannot reach the server'))).toBe('Cannot reach the server');
    expect(runErrorMessage(new Error('boom'))).toBe('boom');
  });
});

describe('the step list', () => {
  it('waits in every step before the first report', () => {
    const steps = runSteps(row({}));
    expect(steps.map((s) => s.state)).toEqual(['waiting', 'waiting']);
    expect(steps[0]?.current).toBe(true);
  });
  it('sets up, then excites the current configuration, the others waiting', () => {
    const up = runSteps(row({}, { stage: 'queued', record: 0 }));
    expect(up.map((s) => s.state)).toEqual(['setting-up', 'waiting']);
    const s = runSteps(row({ session_ids: ['s1'] }, {
      stage: 'exciting', fraction: 0.4, overall: 0.2, angles_deg: [90, 50, -90], session_id: 's1',
    }));
    expect(s.map((x) => x.state)).toEqual(['exciting', 'waiting']);
    expect(s[0]).toMatchObject({ current: true, fraction: 0.4, sessionId: 's1', angles: [90, 50, -90] });
    expect(stepStateText(s[0]!)).toBe('exciting 40 %');
    expect(stepStateText(s[1]!)).toBe('waiting');
  });
  it('shows a finished configuration fitting, then done with its fit, while the next runs', () => {
    const fitting = runSteps(row({ session_ids: ['s1', 's2'] }, { record: 2, configuration: '3', stage: 'exciting', fraction: 0.1 }));
    expect(fitting.map((x) => x.state)).toEqual(['fitting', 'exciting']);
    expect(stepStateText(fitting[0]!)).toBe('recorded · fitting');
    const fitted = runSteps(row({ session_ids: ['s1'] }, {
      record: 2, configuration: '3', stage: 'setting-up', fits: [quality('2', 97.87, 's1')], suggestion: '1', fitted_records: 1,
    }));
    expect(fitted.map((x) => x.state)).toEqual(['done', 'setting-up']);
    expect(stepStateText(fitted[0]!)).toBe('done · fit 97.9 %');
    expect(stepStateText(fitted[0]!, false)).toBe('done');
    expect(fitted[1]?.angles).toEqual([100, 5, -110]); // Table 1's, the report not yet there
  });
  it('ends fitting, then done with every quality once the run is done', () => {
    const last = runSteps(row({}, { record: 2, configuration: '3', stage: 'fitting', fits: [quality('2', 97)] }));
    expect(last.map((x) => x.state)).toEqual(['done', 'fitting']);
    const done = runSteps(row({
      status: 'done', session_ids: ['s1', 's2'],
      result: { device: { quality: [quality('2', 97.9), quality('3', 96.1)] } } as unknown as Identification['result'],
    }));
    expect(done.map((x) => [x.state, x.quality?.fit_percent, x.sessionId])).toEqual([['done', 97.9, 's1'], ['done', 96.1, 's2']]);
  });
  it('marks the configuration that did not complete, the ones before it recorded', () => {
    const failed = runSteps(row({
      status: 'failed', configurations: ['1', '2', '4'], session_ids: ['s1', 's2'],
      error: 'configuration 2 (record 2 of 3) did not complete: session stopped (stopped by user)',
    }));
    expect(failed.map((x) => x.state)).toEqual(['recorded', 'failed', 'not-run']);
    expect(failedRecordIndex('the pooled fit of 2 record(s) failed')).toBeNull();
    const unknown = runSteps(row({ status: 'failed', configurations: ['1', '2'], session_ids: ['s1'], error: 'lost' }));
    expect(unknown.map((x) => x.state)).toEqual(['recorded', 'not-run']);
  });
  it('marks a stopped run by where the stop came: an excitation, between configurations, the fit', () => {
    const stopped = (error: string, session_ids: string[]) =>
      runSteps(row({ status: 'failed', session_ids, error })).map((x) => x.state);
    const kept = 'its 1 session recording is kept';
    expect(stopped(`stopped by ana during configuration 2 (record 1 of 2): its excitation was stopped; ${kept}`, ['s1']))
      .toEqual(['failed', 'not-run']);
    expect(stopped('stopped by ana between configurations, before configuration 3 (2 of 2) was set up: nothing moved '
      + `after the stop; ${kept}`, ['s1'])).toEqual(['recorded', 'not-run']);
    expect(stopped('stopped by ana during the fit: the fit was abandoned and no result stored; its 2 session recordings '
      + 'are kept', ['s1', 's2'])).toEqual(['recorded', 'recorded']);
  });
  it('finds the sessions wherever the row has them', () => {
    expect(runSessionIds(row({ session_ids: null }, { session_ids: ['a'] }))).toEqual(['a']);
    expect(runSessionIds(row({ session_ids: ['b'] }))).toEqual(['b']);
  });
});

describe('texts', () => {
  it('says what the run does and how far it is', () => {
    expect(runStatusText(row({}, { stage: 'queued', record: 0 }))).toMatch(/^Starting/);
    expect(runStatusText(row({}, { stage: 'confirm-pose' }))).toMatch(/waiting for you to set the leg and confirm/);
    expect(runStatusText(row({}, { stage: 'exciting', fraction: 0.25 }))).toBe(
      'Configuration 2 (1 of 2): exciting the leg and recording (25 %)');
    expect(runStatusText(row({}, { stage: 'fitting', record: 2 }))).toBe('All configurations recorded: fitting the joint parameters');
    // A stop under way says so at any stage (the fit's included).
    expect(runStatusText(row({}, { stage: 'fitting', record: 2, stopping: 'stopped by ana' }))).toBe(
      'Stopping the run (stopped by ana): nothing more moves');
    expect(overallPercent({ overall: 0.456 })).toBe(46);
    expect(overallPercent({ overall: 1.3 })).toBe(100);
    expect(overallPercent(null)).toBe(0);
  });
  it('names the suggestion, the fit and the residual with units', () => {
    expect(suggestionText('3')).toBe('The fit suggests configuration 3 next');
    expect(suggestionText(undefined)).toBeNull();
    expect(fitPercentText({ fit_percent: 97.87 })).toBe('97.9 %');
    expect(fitPercentText({ fit_percent: null })).toBe('—');
    expect(millimetres(5.09e-5)).toBe('0.051 mm');
  });
  it('labels the source of each identification', () => {
    const device = { device_id: 'rig-1' } as NonNullable<Identification['result']>['device'];
    expect(sourceLabel({ source: 'device', result: { device } as Identification['result'] })).toBe('pneumatic rig rig-1');
    expect(sourceLabel({ source: 'device', result: null })).toBe('pneumatic rig');
    expect(sourceLabel({ source: 'rig', result: null })).toBe('simulated rig');
    expect(sourceLabel({ source: 'upload', result: null })).toBe('upload');
  });
});
