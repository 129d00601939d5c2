import { Link } from 'react-router-dom';
import type { SessionRead } from '../../api/types';
import { StatusBadge } from '../StatusBadge';

/** The cable session's tau_m calibration: the one in use, "not calibrated" (tau_m = 0), or the manoeuvre itself. */
export function CalibrationNote({ session }: { session: SessionRead & { calibration_id?: number | null } }) {
  const mode = session.mode as string;
  const patient = session.patient_id;
  const profile = patient !== undefined ? <Link to={`/patients/${patient}`}>patient's profile</Link> : "patient's profile";
  return (
    <p className="calib-note" data-testid="calib-note">
      {mode === 'calibration' ? (
        <>
          <StatusBadge tone="neutral" label="calibration manoeuvre" /> <span className="muted">passive, patient relaxed; the fit
            is stored in the {profile} when it ends</span>
        </>
      ) : session.calibration_id != null ? (
        <>
          <StatusBadge tone="ok" label={`τm calibration #${session.calibration_id}`} />{' '}
          <span className="muted">the patient's torque is τ̂ − τ̂m (eq. 18)</span>
        </>
      ) : (
        <>
          <StatusBadge tone="warning" label="not calibrated" />{' '}
          <span className="muted">τ̂m = 0: the estimated patient torque includes the joints' own; calibrate in the {profile}</span>
        </>
      )}
    </p>
  );
}
