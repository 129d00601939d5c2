import type { ClinicalSummary } from '../../lib/clinicalSummary';
import { romRows, summaryRows } from '../../lib/clinicalSummary';
import { formatDateTime } from '../../lib/format';
import { Card } from '../Card';

/** What a clinician reads first: the session's headline numbers and its range of motion. */
export function ClinicalSummaryCard({ summary }: { summary: ClinicalSummary }) {
  const rows = summaryRows(summary);
  const rom = romRows(summary);
  const events = Object.entries(summary.events ?? {});
  return (
    <Card title="Session summary">
      <div className="clinical-summary" data-testid="clinical-summary" data-kind={summary.device_kind}>
        <dl className="kv">
          {rows.map((r) => (
            <div key={r.key} className="kv-row">
              <dt>
                {r.label} {r.unit && <span className="muted">[{r.unit}]</span>}
              </dt>
              <dd className="num" data-testid={`clinical-${r.key}`}>
                {r.value}
              </dd>
            </div>
          ))}
          <div className="kv-row">
            <dt>Events</dt>
            <dd data-testid="clinical-events">{events.length === 0 ? 'none' : events.map(([k, n]) => `${k} ${n}`).join(' · ')}</dd>
          </div>
        </dl>
        {rom.length > 0 && (
          <div className="table-wrap">
            <table className="table table-compact" data-testid="clinical-rom">
              <caption className="muted">Range of motion reached against the plan</caption>
              <thead>
                <tr>
                  <th scope="col">Joint</th>
                  <th scope="col" className="num">
                    Reached
                  </th>
                  <th scope="col" className="num">
                    Planned
                  </th>
                  <th scope="col" className="num">
                    Of planned span [%]
                  </th>
                </tr>
              </thead>
              <tbody>
                {rom.map((r) => (
                  <tr key={r.joint} data-testid={`clinical-rom-${r.joint}`}>
                    <th scope="row">{r.joint}</th>
                    <td className="num">
                      {r.reached} {r.unit}
                    </td>
                    <td className="num">
                      {r.planned} {r.planned === '—' ? '' : r.unit}
                    </td>
                    <td className="num">{r.share}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          </div>
        )}
        {summary.emg && summary.emg_normalisation === 'none' && (
          <p className="chart-note" data-testid="clinical-emg-notice">
            EMG in microvolts, not normalised: this patient has no reference contraction (MVC) recorded before this session.
          </p>
        )}
        {summary.emg && summary.emg_normalisation === 'mvc' && summary.emg.reference && (
          <p className="chart-note" data-testid="clinical-emg-reference">
            EMG in % of the patient's reference contraction (MVC) #{summary.emg.reference.id}
            {summary.emg.reference.recorded_at ? `, recorded ${formatDateTime(summary.emg.reference.recorded_at)}` : ''}: the
            RMS over the RMS of the reference's best 0.5 s. Volts are in the EMG review.
          </p>
        )}
        {summary.notes.map((n) => (
          <p key={n} className="chart-note">
            {n}
          </p>
        ))}
      </div>
    </Card>
  );
}
