import { Link, useNavigate } from 'react-router-dom';
import { patients } from '../api/records';
import { useUser } from '../auth/AuthContext';
import { canEditPatients } from '../auth/roles';
import { Alert, Card } from '../components/Card';
import { PatientForm } from '../components/records/PatientForm';
import { EMPTY_PATIENT_FORM } from '../lib/patientForm';

export function NewPatientPage() {
  const user = useUser();
  const navigate = useNavigate();
  return (
    <>
      <div className="page-header">
        <h1>New patient</h1>
        <span className="spacer" />
        <Link to="/patients">Back to patients</Link>
      </div>
      {!canEditPatients(user) && (
        <Alert tone="warning" title="Your role cannot add patients">
          Ask a therapist or an administrator. The server will refuse the request.
        </Alert>
      )}
      <div className="form">
        <Card>
          <PatientForm
            initial={EMPTY_PATIENT_FORM}
            submitLabel="Create patient"
            onSave={async (request) => {
              const created = await patients.create(request);
              navigate(`/patients/${created.id}`, { replace: true });
            }}
          />
        </Card>
      </div>
    </>
  );
}
