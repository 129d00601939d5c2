import { useEffect, useMemo, useRef, useState } from 'react';
import type uPlot from 'uplot';
import 'uplot/dist/uPlot.min.css';
import { api, errorMessage } from '../../api/client';
import { knee, type EmgCompare, type EmgSeries, type EmgSummary } from '../../api/knee';
import type { SessionRead } from '../../api/types';
import { muscleLabel, V_TO_MV } from '../../lib/emgLive';
import { compareRowsPctMvc, isMvc, pctMvc, type Normalisation, type PctMvcFields } from '../../lib/emgReference';
import { formatDateTime } from '../../lib/format';
import { compareRows, millivolts, num } from '../../lib/kneeFormat';
import { chartOptions, fixedValue, mountChart } from '../../lib/uplotOptions';
import { useLoad } from '../../lib/useLoad';
import { Alert, Card } from '../Card';
import { SelectField } from '../Field';

const HEIGHT = 190;

type Cols = [number[], (number | null)[], (number | null)[], (number | null)[]];

function seriesColumns(series: EmgSeries, channel: string): Cols {
  const c = series.channels[channel];
  const mv = (a: (number | null)[] | undefined) => (a ?? []).map((v) => (v === null ? null : v * V_TO_MV));
  return [series.t_s.map((t) => t ?? Number.NaN), mv(c?.raw_min), mv(c?.raw_max), mv(c?.envelope)];
}

function EmgReviewChart({ channel, data }: { channel: string; data: Cols }) {
  const ref = useRef<HTMLDivElement>(null);
  const plotRef = useRef<uPlot | null>(null);
  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const { plot, destroy } = mountChart(
      chartOptions({
        width: el.clientWidth || 800,
        height: HEIGHT,
        fontSize: 14,
        x: { label: 'time', unit: 's', size: 40, value: fixedValue(3) },
        yAxes: [{ label: 'EMG', unit: 'mV' }],
        series: [
          { label: 'raw min', unit: 'mV', color: '#7d8aa088', width: 1 },
          { label: 'raw max', unit: 'mV', color: '#7d8aa088', width: 1 },
          { label: 'envelope', unit: 'mV', color: '#b3141b', width: 3 },
        ],
        bands: [{ series: [2, 1], fill: '#7d8aa044' }],
        drag: 'zoom',
        crosshairY: false,
        legend: 'live',
      }),
      data,
      el,
    );
    plotRef.current = plot;
    return () => {
      destroy();
      plotRef.current = null;
    };
    // Built once per channel; data arrives through the effect below.
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [channel]);
  useEffect(() => {
    plotRef.current?.setData(data);
  }, [data]);
  return (
    <figure className="review-chart" data-testid={`review-emg-${channel}`} data-points={data[0].length}>
      <figcaption>
        <strong>{muscleLabel(channel)}</strong> <span className="muted">[mV]</span> <span className="mono muted">{channel}</span>
      </figcaption>
      <div ref={ref} className="review-plot" />
    </figure>
  );
}

function SummaryTable({ summary }: { summary: EmgSummary & Normalisation }) {
  const mvc = isMvc(summary);
  return (
    <div className="table-wrap">
      <table className="table table-compact" data-testid="emg-summary">
        <thead>
          <tr>
            <th scope="col">Muscle</th>
            <th scope="col" className="num">
              peak envelope [mV]
            </th>
            <th scope="col" className="num">
              RMS [mV]
            </th>
            <th scope="col" className="num">
              mean envelope [mV]
            </th>
            <th scope="col" className="num">
              max / min amplitude [mV]
            </th>
            {mvc && (
              <>
                <th scope="col" className="num">RMS [%MVC]</th>
                <th scope="col" className="num">mean envelope [%MVC]</th>
                <th scope="col" className="num">peak envelope [%MVC]</th>
              </>
            )}
          </tr>
        </thead>
        <tbody>
          {summary.channels.map((c: EmgSummary['channels'][number] & PctMvcFields) => (
            <tr key={c.name} data-testid={`emg-summary-${c.name}`}>
              <th scope="row">
                {muscleLabel(c.name)} <span className="mono muted">{c.name}</span>
              </th>
              <td className="num">{millivolts(c.peak_envelope)}</td>
              <td className="num">{millivolts(c.rms)}</td>
              <td className="num">{millivolts(c.mean_envelope)}</td>
              <td className="num">
                {millivolts(c.max_amplitude)} / {millivolts(c.min_amplitude)}
              </td>
              {mvc && (
                <>
                  <td className="num" data-testid={`emg-summary-${c.name}-rms-pct-mvc`}>{pctMvc(c.rms_pct_mvc, 1)}</td>
                  <td className="num">{pctMvc(c.mean_envelope_pct_mvc, 1)}</td>
                  <td className="num">{pctMvc(c.peak_envelope_pct_mvc, 1)}</td>
                </>
              )}
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

type EmgCompareNormalised = EmgCompare & { normalisation?: string; reduction_basis?: string; notice?: string | null };

/** Each session's figures over its own reference contraction, when both have one. */
function ComparePctMvcTable({ result }: { result: EmgCompareNormalised }) {
  const rows = compareRowsPctMvc(result.channels as unknown as Parameters<typeof compareRowsPctMvc>[0], muscleLabel);
  return (
    <div className="table-wrap">
      <table className="table table-compact" data-testid="emg-compare-pct-mvc">
        <caption className="muted">In % of each session's reference contraction (MVC)</caption>
        <thead>
          <tr>
            <th scope="col">Muscle</th>
            <th scope="col">Quantity</th>
            <th scope="col" className="num">unassisted [%MVC]</th>
            <th scope="col" className="num">assisted [%MVC]</th>
          </tr>
        </thead>
        <tbody>
          {rows.map((r) => (
            <tr key={`${r.channel}-${r.metric}`}>
              <th scope="row">{r.channel}</th>
              <td>{r.metric}</td>
              <td className="num">{r.unassisted}</td>
              <td className="num">{r.assisted}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

function CompareTable({ result }: { result: EmgCompare }) {
  const rows = compareRows(result.channels, muscleLabel);
  return (
    <div className="table-wrap">
      <table className="table table-compact" data-testid="emg-compare-table">
        <thead>
          <tr>
            <th scope="col">Muscle</th>
            <th scope="col">Quantity</th>
            <th scope="col" className="num">
              unassisted [mV]
            </th>
            <th scope="col" className="num">
              assisted [mV]
            </th>
            <th scope="col" className="num">
              reduction
            </th>
          </tr>
        </thead>
        <tbody>
          {rows.map((r, i) => (
            <tr key={`${r.channel}-${r.metric}`} className={i % 5 === 0 ? 'row-group-start' : undefined}>
              {i % 5 === 0 && (
                <th scope="rowgroup" rowSpan={5}>
                  {r.channel}
                </th>
              )}
              <td>{r.metric}</td>
              <td className="num">{r.unassisted}</td>
              <td className="num">{r.assisted}</td>
              <td className="num">{r.reduction}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

function Compare({ session }: { session: SessionRead }) {
  const others = useLoad(
    async (signal) =>
      (await api.listSessions(signal)).filter(
        (o) =>
          o.id !== session.id &&
          o.patient_id === session.patient_id &&
          o.device_kind === 'knee_exo' &&
          o.state !== 'running' &&
          o.recording?.available !== false,
      ),
    [session.id, session.patient_id],
  );
  const [other, setOther] = useState('');
  const [thisIs, setThisIs] = useState<'assisted' | 'unassisted'>(
    session.mode === 'active-assisted' ? 'assisted' : 'unassisted',
  );
  const [result, setResult] = useState<EmgCompareNormalised | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [loading, setLoading] = useState(false);

  useEffect(() => {
    setResult(null);
    setError(null);
    if (!other) return;
    const ctrl = new AbortController();
    const [a, u] = thisIs === 'assisted' ? [session.id, other] : [other, session.id];
    setLoading(true);
    knee
      .emgCompare(a, u, ctrl.signal)
      .then(setResult)
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setError(errorMessage(err));
      })
      .finally(() => {
        if (!ctrl.signal.aborted) setLoading(false);
      });
    return () => ctrl.abort();
  }, [other, thisIs, session.id]);

  const list = others.data ?? [];
  return (
    <Card title="Assisted versus unassisted (Table 3 of seed 000)">
      <div className="form-row">
        <SelectField
          label="Compare with"
          name="compare-with"
          value={other}
          onChange={(e) => setOther(e.target.value)}
          data-testid="emg-compare-with"
          error={others.error ?? undefined}
          hint={others.data && list.length === 0 ? 'No other knee session of this patient has a recording.' : undefined}
        >
          <option value="">{others.loading ? 'Loading…' : 'Choose another knee session of this patient'}</option>
          {list.map((o) => (
            <option key={o.id} value={o.id}>
              {formatDateTime(o.started_at)} · {o.mode} · {o.state}
            </option>
          ))}
        </SelectField>
        <SelectField
          label="This session is the"
          name="compare-role"
          value={thisIs}
          onChange={(e) => setThisIs(e.target.value === 'assisted' ? 'assisted' : 'unassisted')}
          data-testid="emg-compare-role"
        >
          <option value="assisted">assisted one</option>
          <option value="unassisted">unassisted one</option>
        </SelectField>
      </div>
      {loading && <p className="muted">Computing…</p>}
      {error && (
        <Alert tone="danger" title="Could not compare" testId="emg-compare-error">
          {error}
        </Alert>
      )}
      {result && (
        <>
          <CompareTable result={result} />
          {result.normalisation === 'mvc' && <ComparePctMvcTable result={result} />}
          <p className="chart-note">
            Reduction = (|unassisted| − |assisted|) / |unassisted|; positive means less muscle activity with assistance
            {result.reduction_basis === 'pct_mvc' ? ', taken of the %MVC figures (each session over its own reference)' : ''}.
            Durations: assisted {num(result.duration_s.assisted, 1)} s, unassisted {num(result.duration_s.unassisted, 1)} s.
          </p>
          {result.normalisation !== 'mvc' && (
            <p className="chart-note" data-testid="emg-compare-notice">
              In volts: {result.notice ?? 'neither session has a reference contraction (MVC) recorded before it'}.
            </p>
          )}
        </>
      )}
    </Card>
  );
}

/** The EMG of a knee session: summary per channel, raw and envelope charts, and the comparison. */
export function EmgReview({ session }: { session: SessionRead }) {
  const summary = useLoad(
    async (signal): Promise<EmgSummary & Normalisation> => knee.emgSummary(session.id, signal),
    [session.id],
  );
  const chartsRef = useRef<HTMLDivElement>(null);
  const [series, setSeries] = useState<EmgSeries | null>(null);
  const [seriesError, setSeriesError] = useState<string | null>(null);

  useEffect(() => {
    const ctrl = new AbortController();
    const width = chartsRef.current?.clientWidth ?? 1200;
    knee
      .emgSeries(session.id, Math.min(4000, Math.max(400, 2 * width)), ctrl.signal)
      .then(setSeries)
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setSeriesError(errorMessage(err));
      });
    return () => ctrl.abort();
  }, [session.id]);

  const channels = useMemo(
    () => summary.data?.channels.map((c) => c.name) ?? Object.keys(series?.channels ?? {}),
    [summary.data, series],
  );
  const columns = useMemo(() => {
    const out: Record<string, Cols> = {};
    for (const ch of channels) out[ch] = series ? seriesColumns(series, ch) : [[], [], [], []];
    return out;
  }, [series, channels]);

  return (
    <>
      <Card title="EMG">
        {summary.error && (
          <Alert tone="danger" title="Could not load the EMG summary" testId="emg-summary-error">
            {summary.error}
          </Alert>
        )}
        {summary.data && (
          <>
            <SummaryTable summary={summary.data} />
            <p className="chart-note">
              Over {num(summary.data.duration_s, 1)} s of EMG at {num(summary.data.fs_hz, 0)} Hz; band-pass 20–450 Hz,
              50 Hz notch, envelope low-pass 6 Hz (zero-phase); first {summary.data.settle_s} s of each stretch left out
              (filter start-up);{' '}
              <span data-testid="emg-review-normalisation">
                {isMvc(summary.data)
                  ? `%MVC of the patient's reference contraction #${summary.data.reference?.id} recorded ${formatDateTime(
                      summary.data.reference?.recorded_at ?? null,
                    )} (RMS over its RMS, envelopes over its mean envelope, best ${summary.data.reference?.window_s ?? 0.5} s).`
                  : 'not normalised: this patient has no reference contraction (MVC) recorded before this session.'}
              </span>{' '}
              <span data-testid="emg-review-gaps">
                {summary.data.gaps === 0 ? 'No gaps.' : `${summary.data.gaps} gaps in the recording (filters restarted after each).`}
              </span>
            </p>
          </>
        )}
        {!summary.data && !summary.error && <p className="muted">Loading the EMG…</p>}
        {seriesError && (
          <Alert tone="danger" title="Could not load the EMG charts">
            {seriesError}
          </Alert>
        )}
        <div ref={chartsRef} className="review-charts">
          {channels.map((ch) => (
            <EmgReviewChart key={ch} channel={ch} data={columns[ch] ?? [[], [], [], []]} />
          ))}
        </div>
      </Card>
      <Compare session={session} />
    </>
  );
}
