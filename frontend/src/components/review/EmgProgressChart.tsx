import { useMemo } from 'react';
import { Link } from 'react-router-dom';
import { emgReferences, type EmgReference } from '../../api/emgReference';
import { emgProgress, type ProgressRow } from '../../lib/clinicalSummary';
import { currentReference } from '../../lib/emgReference';
import { useLoad } from '../../lib/useLoad';
import { ProgressChart } from './ProgressChart';

/**
 * The knee sessions' EMG RMS per muscle over the visits: in %MVC of the reference
 * contraction each session had, else in µV with a notice saying why and how to
 * record a reference (as the session summary does).
 */
export function EmgProgressChart({ rows, patientId }: { rows: ProgressRow[]; patientId: number }) {
  const emg = useMemo(() => emgProgress(rows), [rows]);
  const lines = useMemo(() => emg?.lines.map(({ label, values }) => ({ label, values })) ?? [], [emg]);
  // In volts only: whether the patient has a reference at all decides the notice's words.
  const volts = emg?.basis === 'volts';
  const refs = useLoad<EmgReference[] | null>(
    (signal) => (volts ? emgReferences.list(patientId, signal, true) : Promise.resolve(null)),
    [patientId, volts],
  );
  if (!emg) return null;
  const n = emg.withoutReference;
  const trials = emg.trials > 0 ? ' The reference trials themselves are not plotted (a gap on their date).' : '';
  return (
    <div className="progress-emg" data-testid="progress-emg" data-basis={emg.basis}>
      <ProgressChart
        title="Muscle activity (EMG RMS)"
        unit={emg.unit}
        xs={emg.xs}
        lines={lines}
        testId="progress-chart-knee_exo-emg"
      />
      {emg.basis === 'mvc' ? (
        <p className="chart-note" data-testid="progress-emg-reference">
          In % of the reference contraction (MVC) recorded before each session
          {n > 0 ? `; ${n} earlier session${n === 1 ? '' : 's'} had none and ${n === 1 ? 'is' : 'are'} left out` : ''}.
          {trials}
        </p>
      ) : !refs.data ? (
        // Not known yet (or not readable) whether the patient has one: no claim either way.
        <p className="chart-note" data-testid="progress-emg-notice">
          EMG in volts: not normalised by a reference contraction (MVC).
        </p>
      ) : currentReference(refs.data) ? (
        <p className="chart-note" data-testid="progress-emg-notice">
          EMG in volts: these sessions were recorded before the patient&apos;s MVC reference. Knee sessions from now on
          compare in %MVC.{trials}
        </p>
      ) : (
        <p className="chart-note" data-testid="progress-emg-notice">
          No MVC reference recorded: EMG in volts. <Link to={`/patients/${patientId}`}>Record one</Link> on the knee
          exoskeleton to compare in %MVC.
        </p>
      )}
    </div>
  );
}
