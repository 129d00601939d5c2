import { Link } from 'react-router-dom';
import { patients } from '../../api/records';
import { useLoad } from '../../lib/useLoad';

/** Link to a patient's profile, by name once loaded ("Patient #id" until then, or if not visible). */
export function PatientLink({ id, testId }: { id: number; testId?: string }) {
  const p = useLoad((signal) => patients.get(id, signal), [id]);
  return (
    <Link to={`/patients/${id}`} data-testid={testId}>
      {p.data?.name ?? `Patient #${id}`}
    </Link>
  );
}
