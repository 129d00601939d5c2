import { describe, expect, it } from 'vitest';
import type { Identification } from '../api/identification';
import { latestIdentifiedLeg } from './identifiedLeg';

function row(id: number, created_at: string, status: Identification['status'], k?: number): Identification {
  return {
    id,
    patient_id: 1,
    created_by: 2,
    created_at,
    finished_at: null,
    source: 'upload',
    status,
    error: null,
    configurations: ['1'],
    result:
      k === undefined
        ? null
        : ({
            equivalent: {
              configuration: '1',
              mass_kg: 3,
              damping_N_s_per_m: 400,
              stiffness_N_per_m: k,
              std: { mass_kg: 0.1, damping_N_s_per_m: null, stiffness_N_per_m: 5 },
            },
          } as unknown as Identification['result']),
  };
}

describe('latestIdentifiedLeg', () => {
  it('takes the newest finished fit, with missing standard errors as 0', () => {
    const leg = latestIdentifiedLeg([
      row(1, '2026-12-01T10:00:00Z', 'done', 900),
      row(3, '2026-12-13T10:00:00Z', 'running'),
      row(2, '2026-12-10T10:00:00Z', 'done', 1000),
    ]);
    expect(leg).toEqual({
      leg: { mass_kg: 3, damping_N_s_per_m: 400, stiffness_N_per_m: 1000 },
      std: { mass_kg: 0.1, damping_N_s_per_m: 0, stiffness_N_per_m: 5 },
    });
  });

  it('is null without a finished fit', () => {
    expect(latestIdentifiedLeg([row(1, '2026-12-01T10:00:00Z', 'failed')])).toBeNull();
    expect(latestIdentifiedLeg([])).toBeNull();
  });
});
