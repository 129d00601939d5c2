import { useMemo } from 'react';
import type { Equivalent, IdentificationResult, RecordFit } from '../../api/identification';
import { percent, residual, sig } from '../../lib/identification';
import { TraceChart, type TraceSeries } from './TraceChart';

const MEASURED = '#0b4fc4';
const PREDICTED = '#d06a00';
const RESIDUAL = '#3b4657';

function RecordCharts({ fit, index }: { fit: RecordFit; index: number }) {
  const tr = fit.traces;
  const { x, fitSeries, resSeries } = useMemo(() => {
    if (!tr) return { x: [], fitSeries: [], resSeries: [] };
    const mm = (v: number[]) => v.map((m) => m * 1000);
    const fitSeries: TraceSeries[] = [
      { label: 'measured [mm]', values: mm(tr.measured_m), color: MEASURED, width: 2 },
      { label: 'predicted [mm]', values: mm(tr.predicted_m), color: PREDICTED, width: 2, dash: [8, 4] },
    ];
    const resSeries: TraceSeries[] = [{ label: 'measured − predicted [mm]', values: mm(residual(tr)), color: RESIDUAL, width: 1 }];
    return { x: tr.t_s, fitSeries, resSeries };
  }, [tr]);
  return (
    <div className="ident-record" data-testid={`fit-record-${index}`}>
      <h3>
        Record {index + 1} · configuration {fit.configuration.label}{' '}
        <span className="muted">
          ({fit.configuration.angles_deg.map((a) => `${a}°`).join(', ')}) · RMS residual {sig(fit.rms_residual_m * 1000, 2)} mm ·
          held-out {fit.validation_rms_m === null ? '—' : `${sig(fit.validation_rms_m * 1000, 2)} mm`} · noise{' '}
          {sig(fit.noise_std_m * 1000, 2)} mm
        </span>
      </h3>
      {tr ? (
        <>
          <TraceChart x={x} series={fitSeries} yLabel="displacement [mm]" testId={`fit-chart-${index}`} />
          <TraceChart x={x} series={resSeries} yLabel="residual [mm]" height={150} testId={`residual-chart-${index}`} />
        </>
      ) : (
        <p className="muted">No traces stored for this record.</p>
      )}
    </div>
  );
}

function pm(value: number, std: number | null): string {
  return std === null ? sig(value) : `${sig(value)} ± ${sig(2 * std, 2)}`;
}

export function EquivalentTable({ rows }: { rows: Equivalent[] }) {
  return (
    <div className="table-wrap">
      <table className="table" data-testid="equivalent-table">
        <caption className="table-caption">Equivalent foot impedance from the 3-DOF fit (± 2σ)</caption>
        <thead>
          <tr>
            <th>Configuration</th>
            <th className="num">m_f [kg]</th>
            <th className="num">c_f [N·s/m]</th>
            <th className="num">k_f [N/m]</th>
          </tr>
        </thead>
        <tbody>
          {rows.map((e) => (
            <tr key={e.configuration}>
              <th scope="row">{e.configuration}</th>
              <td className="num">{pm(e.mass_kg, e.std.mass_kg)}</td>
              <td className="num">{pm(e.damping_N_s_per_m, e.std.damping_N_s_per_m)}</td>
              <td className="num">{pm(e.stiffness_N_per_m, e.std.stiffness_N_per_m)}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

export function FootModelTable({ result }: { result: IdentificationResult }) {
  const foot = result.foot_model ?? {};
  const labels = Object.keys(foot).sort();
  if (!labels.length) return null;
  return (
    <div className="table-wrap">
      <table className="table" data-testid="foot-model-table">
        <caption className="table-caption">3-parameter foot model (eq. 1) fitted per configuration, for comparison (± 2σ)</caption>
        <thead>
          <tr>
            <th>Configuration</th>
            <th className="num">M [kg]</th>
            <th className="num">C [N·s/m]</th>
            <th className="num">K [N/m]</th>
            <th className="num">RMS residual [mm]</th>
          </tr>
        </thead>
        <tbody>
          {labels.map((label) => {
            const f = foot[label]!;
            return (
              <tr key={label}>
                <th scope="row">{label}</th>
                {(['M', 'C', 'K'] as const).map((k) => (
                  <td className="num" key={k}>
                    {pm(f.parameters[k].value, f.parameters[k].std)}
                    {!f.parameters[k].identifiable && <span className="badge badge-danger badge-inline">unidentifiable</span>}
                  </td>
                ))}
                <td className="num">{sig(f.fit.rms_residual_m * 1000, 2)}</td>
              </tr>
            );
          })}
        </tbody>
      </table>
    </div>
  );
}

/** Fit quality line: residual, held-out, prior, unidentifiable list. */
export function FitSummary({ result }: { result: IdentificationResult }) {
  return (
    <dl className="kv-inline" data-testid="fit-summary">
      <div>
        <dt>RMS residual</dt>
        <dd>{sig(result.fit.rms_residual_m * 1000, 2)} mm</dd>
      </div>
      <div>
        <dt>Held-out RMS</dt>
        <dd>{result.fit.validation_rms_m === null ? '—' : `${sig(result.fit.validation_rms_m * 1000, 2)} mm`}</dd>
      </div>
      <div>
        <dt>Unidentifiable</dt>
        <dd data-testid="fit-unidentifiable">{result.unidentifiable.length ? result.unidentifiable.join(', ') : 'none'}</dd>
      </div>
      <div>
        <dt>Threshold</dt>
        <dd>data σ/value &gt; {percent(result.unidentifiable_threshold_rel_std)}</dd>
      </div>
      {result.prior && (
        <div>
          <dt>Inertia prior</dt>
          <dd>
            ± {percent(result.prior.rel_std)} ({result.prior.source})
          </dd>
        </div>
      )}
    </dl>
  );
}

export function RecordFits({ records }: { records: RecordFit[] }) {
  return (
    <>
      {records.map((r, i) => (
        <RecordCharts key={i} fit={r} index={i} />
      ))}
    </>
  );
}
