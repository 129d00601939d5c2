import { useCallback, useEffect, useMemo, useRef, useState, type FormEvent } from 'react';
import { ApiError, errorMessage } from '../api/client';
import { knee, type DesignRequest, type DesignResponse } from '../api/knee';
import { Button } from '../components/Button';
import { Alert, Card } from '../components/Card';
import { Disclosure } from '../components/Disclosure';
import { TextField } from '../components/Field';
import { FrequencyChart, type FrequencySeries } from '../components/knee/FrequencyChart';
import { FeasibleSetDetails, KneeFeasibleSet } from '../components/knee/KneeFeasibleSet';
import { DEFAULT_DESIGN_FORM, DESIGN_FIELDS, validateDesignForm, type DesignField, type DesignValues } from '../lib/designForm';
import { gain, num, percentOfRatio, RAD_TO_DEG, toDb } from '../lib/kneeFormat';

const COLORS = { unassisted: '#3b4657', ofac: '#d06a00', fuzzy_ofac: '#0b4fc4' };

function curves(pick: (k: 'unassisted' | 'ofac' | 'fuzzy_ofac') => (number | null)[]): FrequencySeries[] {
  return [
    { label: 'unassisted', values: pick('unassisted'), color: COLORS.unassisted, width: 2, dash: [10, 5] },
    { label: 'OFAC (one band)', values: pick('ofac'), color: COLORS.ofac, width: 2, dash: [3, 4] },
    { label: 'fuzzy OFAC', values: pick('fuzzy_ofac'), color: COLORS.fuzzy_ofac, width: 3 },
  ];
}

function DesignTables({ d }: { d: DesignResponse }) {
  return (
    <div className="grid-2 grid-2-even">
      <Card title="Bands and gains">
        <div className="table-wrap">
          <table className="table table-compact" data-testid="design-bands">
            <thead>
              <tr>
                <th scope="col">Rule</th>
                <th scope="col" className="num">
                  band [rad/s]
                </th>
                <th scope="col" className="num">
                  α
                </th>
                <th scope="col" className="num">
                  β [s]
                </th>
                <th scope="col" className="num">
                  assistance ratio in the band
                </th>
              </tr>
            </thead>
            <tbody>
              {d.bands.map((b) => (
                <tr key={b.name} data-testid={`design-band-${b.name}`}>
                  <th scope="row">{b.name}</th>
                  <td className="num">
                    {num(b.w_lo_rad_s, 3)}–{num(b.w_hi_rad_s, 3)}
                  </td>
                  <td className="num">{gain(b.alpha)}</td>
                  <td className="num">{gain(b.beta)}</td>
                  <td className="num">{percentOfRatio(b.assistance_ratio)}</td>
                </tr>
              ))}
              <tr data-testid="design-band-ofac">
                <th scope="row">OFAC (one band)</th>
                <td className="num">0–{num(d.w_f_rad_s, 3)}</td>
                <td className="num">{gain(d.ofac.alpha)}</td>
                <td className="num">{gain(d.ofac.beta)}</td>
                <td className="num">{percentOfRatio(d.assistance_ratio.ofac)}</td>
              </tr>
            </tbody>
          </table>
        </div>
        <p className="chart-note">
          Rules of a zero-order TSK system over the movement frequency, each optimised for this patient on its band (eq.
          36); trapezoidal memberships cross at the band edges. x_md = α x_h + β ẋ_h (eq. 34).
        </p>
      </Card>
      <Card title="Assistance and constraints">
        <dl className="kv" data-testid="design-ratios">
          <dt>Assistance ratio over 0–w_f, fuzzy OFAC</dt>
          <dd data-testid="design-ratio-fuzzy">{percentOfRatio(d.assistance_ratio.fuzzy_ofac)}</dd>
          <dt>Assistance ratio, OFAC (one band)</dt>
          <dd data-testid="design-ratio-ofac">{percentOfRatio(d.assistance_ratio.ofac)}</dd>
          {d.assistance_ratio.ias !== undefined && (
            <>
              <dt>Assistance ratio, integral admittance shaping</dt>
              <dd>{percentOfRatio(d.assistance_ratio.ias)}</dd>
            </>
          )}
          <dt>Worst point-wise assistance (must be ≥ 0)</dt>
          <dd>{percentOfRatio(d.worst_pointwise_assistance, 2)}</dd>
          <dt>Worst relative phase change (must be ≤ δ = {num(d.delta, 2)})</dt>
          <dd>{num(d.worst_phase_ratio, 3)}</dd>
          <dt>Stability bound α &lt; 1 + K_h/K_s</dt>
          <dd>{gain(d.stability_bounds.alpha_max)}</dd>
          <dt>Natural frequency √(K_h/I_h) [rad/s]</dt>
          <dd>{num(d.natural_frequency_rad_s, 3)}</dd>
          <dt>Design time [s]</dt>
          <dd>{num(d.design_time_s, 2)}</dd>
        </dl>
      </Card>
    </div>
  );
}

/** Where each band's designed gains lie in its feasible set (eq. 36), as the New session page draws them. */
function FeasibleSetCard({ d }: { d: DesignResponse }) {
  return (
    <Card title="Where the designed help lies, per movement speed">
      {d.feasible_sets ? (
        <>
          <KneeFeasibleSet sets={d.feasible_sets} testId="design-feasible-set" />
          <Disclosure storageKey="knee-design-page-details" title="Engineering details" testId="design-feasible-details">
            <FeasibleSetDetails sets={d.feasible_sets} bands={d.bands} />
          </Disclosure>
        </>
      ) : (
        // δ → 0 leaves a band's set without an interior: the design stands, there is nothing to shade.
        <p className="muted" data-testid="design-feasible-set-none">
          No region to draw for these settings{d.notes?.length ? `: ${d.notes.join('; ')}` : ''}.
        </p>
      )}
    </Card>
  );
}

/** The per-patient fuzzy OFAC design of seed 000: inputs, feasible sets, Bode plots, assistance ratio, bands and gains. */
export function AssistDesignPage() {
  const [values, setValues] = useState<DesignValues>(DEFAULT_DESIGN_FORM);
  const [errors, setErrors] = useState<Partial<Record<DesignField, string>>>({});
  const [result, setResult] = useState<DesignResponse | null>(null);
  const [error, setError] = useState<{ title: string; message: string } | null>(null);
  const [pending, setPending] = useState(false);
  const ctrlRef = useRef<AbortController | null>(null);

  const run = useCallback(async (request: DesignRequest) => {
    ctrlRef.current?.abort();
    const ctrl = new AbortController();
    ctrlRef.current = ctrl;
    setPending(true);
    setError(null);
    try {
      setResult(await knee.design(request, ctrl.signal));
    } catch (err) {
      if (ctrl.signal.aborted) return;
      const title = err instanceof ApiError && err.status === 422 ? 'No design for these values (422)' : 'Could not design';
      setError({ title, message: errorMessage(err) });
    } finally {
      if (!ctrl.signal.aborted) setPending(false);
    }
  }, []);

  // The paper's Table 2 design on arrival, so the page opens with its plots.
  useEffect(() => {
    const { request } = validateDesignForm(DEFAULT_DESIGN_FORM);
    if (request) void run(request);
    return () => ctrlRef.current?.abort();
  }, [run]);

  const onSubmit = (e: FormEvent) => {
    e.preventDefault();
    const { errors: found, request } = validateDesignForm(values);
    setErrors(found);
    if (request) void run(request);
  };

  const d = result;
  const charts = useMemo(() => {
    if (!d) return null;
    const b = d.bode;
    const edges = d.bands.slice(1).map((band) => ({ w: band.w_lo_rad_s, label: `${num(band.w_lo_rad_s, 2)} rad/s` }));
    return {
      edges,
      magnitude: curves((k) => b.magnitude_rad_per_N_m[k].map(toDb)),
      phase: curves((k) => b.phase_rad[k].map((v) => v * RAD_TO_DEG)),
      assistance: [
        { label: 'OFAC (one band)', values: b.pointwise_assistance.ofac.map((v) => v * 100), color: COLORS.ofac, dash: [3, 4] },
        { label: 'fuzzy OFAC', values: b.pointwise_assistance.fuzzy_ofac.map((v) => v * 100), color: COLORS.fuzzy_ofac, width: 3 },
      ] as FrequencySeries[],
    };
  }, [d]);

  return (
    <>
      <div className="page-header">
        <h1>Assistance design</h1>
        <span className="muted">knee exoskeleton, fuzzy OFAC (seed 000)</span>
      </div>
      <Card title="Patient and actuator (1-DOF knee model, eq. 33–35)">
        <form onSubmit={onSubmit} noValidate data-testid="design-form">
          <div className="form-row form-row-wrap">
            {DESIGN_FIELDS.map(({ field, label, unit }) => (
              <TextField
                key={field}
                label={label}
                unit={unit}
                name={field}
                inputMode="decimal"
                data-testid={`design-${field}`}
                value={values[field]}
                onChange={(e) => {
                  const v = e.target.value;
                  setValues((old) => ({ ...old, [field]: v }));
                  setErrors((errs) => ({ ...errs, [field]: undefined }));
                }}
                error={errors[field]}
              />
            ))}
          </div>
          <div className="form-actions">
            <Button type="submit" variant="primary" disabled={pending} data-testid="btn-design">
              {pending ? 'Designing…' : 'Design'}
            </Button>
            <Button
              type="button"
              onClick={() => {
                setValues(DEFAULT_DESIGN_FORM);
                setErrors({});
              }}
            >
              Table 2 values
            </Button>
          </div>
          <p className="chart-note">
            Defaults: Table 2 of seed 000 (human I_h, B_h, K_h; SEA K_s, B_s at the knee), the paper&apos;s 10 rad/s range;
            the paper gives no δ.
          </p>
        </form>
      </Card>
      {error && (
        <Alert tone="danger" title={error.title} testId="design-error">
          {error.message}
        </Alert>
      )}
      {d && charts && (
        <>
          <FeasibleSetCard d={d} />
          <Card title="Integral admittance Y(jω) = x_h / F_h">
            <FrequencyChart
              testId="design-bode-magnitude"
              title="Magnitude"
              yLabel="|Y| [dB re 1 rad/(N·m)]"
              w={d.bode.w_rad_s}
              series={charts.magnitude}
              edges={charts.edges}
            />
            <FrequencyChart
              testId="design-bode-phase"
              title="Phase"
              yLabel="∠Y [°]"
              w={d.bode.w_rad_s}
              series={charts.phase}
              edges={charts.edges}
            />
          </Card>
          <Card title="Point-wise assistance ratio PA(ω) = |Y_a| / |Y_u| − 1 (eq. 38)">
            <FrequencyChart
              testId="design-assistance"
              title="Point-wise assistance"
              yLabel="PA [%]"
              w={d.bode.w_rad_s}
              series={charts.assistance}
              edges={charts.edges}
            />
          </Card>
          <DesignTables d={d} />
        </>
      )}
    </>
  );
}
