import { useState } from 'react';
import { Link, useParams } from 'react-router-dom';
import { ApiError } from '../api/client';
import { patients } from '../api/records';
import type { Patient } from '../api/recordTypes';
import { useUser } from '../auth/AuthContext';
import { canEditPatients, canStartSessions, isAdmin } from '../auth/roles';
import { Alert, Card } from '../components/Card';
import { EmgReferenceCard } from '../components/emg/EmgReferenceCard';
import { CableCalibrationCard } from '../components/calibration/CableCalibrationCard';
import { AnthropometricsForm } from '../components/records/AnthropometricsForm';
import { AssignmentsEditor, StaffIds } from '../components/records/AssignmentsEditor';
import { LimitsForm } from '../components/records/LimitsForm';
import { PatientForm } from '../components/records/PatientForm';
import { Timeline } from '../components/records/Timeline';
import { formatAge } from '../lib/age';
import { patientPatch, patientToForm } from '../lib/patientForm';
import { useLoad } from '../lib/useLoad';

/** PUT answers are not pinned down by the contract: take a full Patient when sent, else reload. */
function isPatient(x: unknown): x is Patient {
  return x !== null && typeof x === 'object' && 'id' in x && 'limits' in x && 'anthropometrics' in x;
}

function Demographics({ patient }: { patient: Patient }) {
  return (
    <dl className="kv kv-left" data-testid="patient-demographics">
      <dt>Name</dt>
      <dd>{patient.name}</dd>
      <dt>Birth date</dt>
      <dd>{patient.birth_date}</dd>
      <dt>Sex</dt>
      <dd>{patient.sex}</dd>
      <dt>Height</dt>
      <dd>{patient.height_m} m</dd>
      <dt>Mass</dt>
      <dd>{patient.mass_kg} kg</dd>
      <dt>Notes</dt>
      <dd className="notes">{patient.notes || '—'}</dd>
    </dl>
  );
}

export function PatientProfilePage() {
  const { id: rawId = '' } = useParams();
  const id = /^\d+$/.test(rawId) ? Number(rawId) : null;
  const user = useUser();
  const load = useLoad((signal) => (id === null ? Promise.reject(new ApiError(404, 'Not a patient id')) : patients.get(id, signal)), [id]);
  const timeline = useLoad((signal) => (id === null ? Promise.resolve([]) : patients.timeline(id, signal)), [id]);
  const [dirty, setDirty] = useState(false);
  const patient = load.data;

  if (!patient) {
    if (load.error) {
      const notFound = load.cause instanceof ApiError && (load.cause.status === 404 || load.cause.status === 403);
      return (
        <>
          <h1>Patient</h1>
          <Alert tone="danger" title={notFound ? 'Patient not found' : 'Could not load the patient'} testId="patient-error">
            {notFound ? 'There is no such patient, or it is not shared with you.' : load.error}{' '}
            <Link to="/patients">Back to patients</Link>
          </Alert>
        </>
      );
    }
    return <p className="muted">Loading patient…</p>;
  }

  const editable = canEditPatients(user);
  const afterSave = (answer: unknown) => {
    if (isPatient(answer)) load.setData(answer);
    else load.reload();
    timeline.reload();
  };

  return (
    <>
      <div className="page-header">
        <h1 data-testid="patient-name">{patient.name}</h1>
        <span className="muted patient-sub">
          {formatAge(patient.birth_date)} · {patient.sex} · born {patient.birth_date}
        </span>
        <span className="spacer" />
        <Link className="btn" to={`/patients/${patient.id}/progress`} data-testid="btn-progress-for-patient">
          Progress
        </Link>
        <Link className="btn" to={`/patients/${patient.id}/identification`} data-testid="btn-identification-for-patient">
          Leg identification
        </Link>
        {canStartSessions(user) && (
          <Link
            className="btn btn-primary"
            to={`/session/new?patient=${patient.id}`}
            data-testid="btn-start-session-for-patient"
          >
            Start session
          </Link>
        )}
      </div>
      {load.error && (
        <Alert tone="warning" title="Could not refresh the patient">
          {load.error}
        </Alert>
      )}

      <div className="grid-2 grid-profile">
        <div>
          <Card title={<>Demographics{dirty && <span className="muted"> · unsaved changes</span>}</>}>
            {editable ? (
              <PatientForm
                key={patient.id}
                initial={patientToForm(patient)}
                submitLabel="Save demographics"
                onDirtyChange={setDirty}
                onSave={async (request) => {
                  const patch = patientPatch(patient, request);
                  if (Object.keys(patch).length === 0) return;
                  afterSave(await patients.patch(patient.id, patch));
                }}
              />
            ) : (
              <Demographics patient={patient} />
            )}
          </Card>
          <Card title="Clinical limits">
            <LimitsForm
              key={patient.id}
              limits={patient.limits}
              editable={editable}
              onSave={async (limits) => afterSave(await patients.putLimits(patient.id, limits))}
            />
          </Card>
          <Card title="Segment anthropometrics">
            <AnthropometricsForm
              key={patient.id}
              anthropometrics={patient.anthropometrics}
              editable={editable}
              onSave={async (segments) => afterSave(await patients.putAnthropometrics(patient.id, segments))}
            />
          </Card>
        </div>
        <div>
          <Card title="Care team">
            {isAdmin(user) ? (
              <AssignmentsEditor
                current={{ therapist_ids: patient.therapist_ids, viewer_ids: patient.viewer_ids ?? [] }}
                onSave={async (next) => afterSave(await patients.putAssignments(patient.id, next))}
              />
            ) : (
              <dl className="kv kv-left" data-testid="patient-staff">
                <dt>Therapists</dt>
                <dd>
                  <StaffIds ids={patient.therapist_ids} me={user.id} />
                </dd>
                <dt>Viewers</dt>
                <dd>
                  <StaffIds ids={patient.viewer_ids ?? []} me={user.id} />
                </dd>
              </dl>
            )}
          </Card>
          <Card title="History">
            {timeline.error && (
              <Alert tone="danger" title="Could not load the history">
                {timeline.error}
              </Alert>
            )}
            {timeline.data ? <Timeline entries={timeline.data} /> : !timeline.error && <p className="muted">Loading…</p>}
          </Card>
        </div>
      </div>
      <CableCalibrationCard patientId={patient.id} />
      <EmgReferenceCard patientId={patient.id} />
    </>
  );
}
