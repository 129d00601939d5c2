import { describe, expect, it } from 'vitest';
import { parseStreamMessage, streamUrl } from './stream';

describe('streamUrl', () => {
  it('uses ws for http and wss for https, on the same host', () => {
    expect(streamUrl('abc', { protocol: 'http:', host: 'localhost:8000' })).toBe(
      'ws://localhost:8000/api/sessions/abc/stream',
    );
    expect(streamUrl('a/b', { protocol: 'https:', host: 'clinic.example' })).toBe(
      'wss://clinic.example/api/sessions/a%2Fb/stream',
    );
  });
});

describe('parseStreamMessage', () => {
  it('parses telemetry and trims unequal arrays to the shortest', () => {
    const msg = parseStreamMessage(
      JSON.stringify({
        type: 'telemetry',
        samples: { t_s: [0, 0.016], x_d_m: [0, 1], x_c_m: [0, 1], x_m: [0, null], force_N: [1] },
      }),
    );
    expect(msg).toEqual({
      type: 'telemetry',
      samples: { t_s: [0], x_d_m: [0], x_c_m: [0], x_m: [0], force_N: [1] },
    });
  });

  it('turns non-numbers into NaN', () => {
    const msg = parseStreamMessage(
      JSON.stringify({ type: 'telemetry', samples: { t_s: [1], x_d_m: [null], x_c_m: ['x'], x_m: [0], force_N: [2] } }),
    );
    expect(msg?.type === 'telemetry' && msg.samples.x_d_m?.[0]).toBeNaN();
  });

  it('keeps any channel of any device kind', () => {
    const msg = parseStreamMessage(
      JSON.stringify({ type: 'telemetry', samples: { t_s: [0, 0.01], knee_angle_rad: [0.1, 0.2], alpha: [1, 1] } }),
    );
    expect(msg).toEqual({ type: 'telemetry', samples: { t_s: [0, 0.01], knee_angle_rad: [0.1, 0.2], alpha: [1, 1] } });
  });

  it('parses EMG messages with their counters', () => {
    const msg = parseStreamMessage(
      JSON.stringify({
        type: 'emg',
        channels: ['rectus_femoris'],
        unit: 'V',
        raw: { t_s: [0, 0.004], rectus_femoris: [1e-4, -2e-4] },
        envelope: { t_s: [0], rectus_femoris: [5e-5] },
        frames: 3,
        gaps: 1,
        missing_samples: 20,
        rejected: 'x',
      }),
    );
    expect(msg).toEqual({
      type: 'emg',
      channels: ['rectus_femoris'],
      unit: 'V',
      raw: { t_s: [0, 0.004], rectus_femoris: [1e-4, -2e-4] },
      envelope: { t_s: [0], rectus_femoris: [5e-5] },
      frames: 3,
      gaps: 1,
      missing_samples: 20,
      rejected: 0,
    });
    expect(parseStreamMessage('{"type":"emg","channels":["a"],"raw":{"t_s":[1]}}')).toBeNull();
  });

  it('parses session messages', () => {
    const msg = parseStreamMessage(JSON.stringify({ type: 'session', session: { id: 's1', state: 'stopped' } }));
    expect(msg).toMatchObject({ type: 'session', session: { id: 's1', state: 'stopped' } });
  });

  it('rejects malformed input', () => {
    expect(parseStreamMessage('not json')).toBeNull();
    expect(parseStreamMessage('null')).toBeNull();
    expect(parseStreamMessage('{"type":"other"}')).toBeNull();
    expect(parseStreamMessage('{"type":"telemetry","samples":{"t_s":[1]}}')).toBeNull();
    expect(parseStreamMessage('{"type":"session","session":{"id":1}}')).toBeNull();
  });
});
