import { useState, type FormEvent } from 'react';
import { errorMessage } from '../../api/client';
import { identifications, type Identification } from '../../api/identification';
import { checkRecordCsv, parseConfigurations, parseDuration, type CsvCheck } from '../../lib/identification';
import { Button } from '../Button';
import { Alert } from '../Card';
import { TextField } from '../Field';

/** Start a run on the simulated rig: the configurations in order (or follow the suggestions), the record length. */
export function RigRunForm({ patientId, disabled, onStarted }: {
  patientId: number;
  disabled: boolean;
  onStarted: (row: Identification) => void;
}) {
  const [configurations, setConfigurations] = useState('');
  const [duration, setDuration] = useState('20');
  const [errors, setErrors] = useState<{ configurations?: string; duration?: string }>({});
  const [serverError, setServerError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);

  const submit = async (e: FormEvent) => {
    e.preventDefault();
    const c = parseConfigurations(configurations);
    const d = parseDuration(duration);
    setErrors({ configurations: c.ok ? undefined : c.error, duration: d.ok ? undefined : d.error });
    if (!c.ok || !d.ok) return;
    setBusy(true);
    setServerError(null);
    try {
      onStarted(await identifications.startRigRun(patientId, { duration_s: d.value, ...(c.value ? { configurations: c.value } : {}) }));
    } catch (err) {
      setServerError(errorMessage(err));
    } finally {
      setBusy(false);
    }
  };

  return (
    <form onSubmit={(e) => void submit(e)} data-testid="rig-run-form" noValidate>
      <p className="muted">
        <strong>Simulated rig.</strong> The leg is the nonlinear 3-DOF model with the simulated patient&apos;s parameters
        (Table 3 nominal), computed on the server: no rig moves (for the pneumatic rig, use “Identify on the rig” above). Per configuration: a random force designed from
        the last fit, every sample checked against the 20 mm safe limit, 1 kHz recording, pooled fit of all records so far,
        then the suggested next configuration.
      </p>
      <div className="form-row">
        <TextField label="Configurations" hint="e.g. 1 2 3 4; empty: start with 2 and follow the suggestions (4 records)"
          value={configurations} onChange={(e) => setConfigurations(e.target.value)} error={errors.configurations}
          data-testid="rig-configurations" />
        <TextField label="Record length" unit="s" inputMode="decimal" value={duration} hint="the paper: 20 s"
          onChange={(e) => setDuration(e.target.value)} error={errors.duration} data-testid="rig-duration" />
      </div>
      {serverError && <Alert tone="danger" title="The run was not started" testId="rig-run-error">{serverError}</Alert>}
      <Button type="submit" variant="primary" disabled={disabled || busy} data-testid="btn-start-rig-run">
        {busy ? 'Starting…' : 'Start simulated-rig run'}
      </Button>
    </form>
  );
}

interface PickedFile {
  name: string;
  text: string;
  configuration: string;
  check: CsvCheck;
}

/** Upload recorded CSV files, one per configuration, checked in the browser first (columns, rows). */
export function UploadForm({ patientId, disabled, onStarted }: {
  patientId: number;
  disabled: boolean;
  onStarted: (row: Identification) => void;
}) {
  const [files, setFiles] = useState<PickedFile[]>([]);
  const [serverError, setServerError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);

  const add = async (list: FileList | null) => {
    if (!list) return;
    const picked = await Promise.all(
      Array.from(list).map(async (f, i) => {
        const text = await f.text();
        // A digit 1-4 in the name (record_3.csv) is a good first guess of the configuration.
        const guess = /([1-4])(?!.*[1-4])/.exec(f.name)?.[1] ?? String(((files.length + i) % 4) + 1);
        return { name: f.name, text, configuration: guess, check: checkRecordCsv(text) };
      }),
    );
    setFiles((old) => [...old, ...picked].slice(0, 8));
    setServerError(null);
  };

  const submit = async (e: FormEvent) => {
    e.preventDefault();
    if (!files.length || files.some((f) => !f.check.ok)) return;
    setBusy(true);
    setServerError(null);
    try {
      onStarted(await identifications.upload(patientId, { records: files.map((f) => ({ configuration: f.configuration, csv: f.text })) }));
      setFiles([]);
    } catch (err) {
      setServerError(errorMessage(err)); // the server's 422 names the record and the row
    } finally {
      setBusy(false);
    }
  };

  const ready = files.length > 0 && files.every((f) => f.check.ok);
  return (
    <form onSubmit={(e) => void submit(e)} data-testid="upload-form">
      <p className="muted">
        CSV files with the columns <code>t_s,force_N,displacement_m</code> (force and displacement vertical, positive up, the
        displacement from the pose&apos;s equilibrium); one file per configuration.
      </p>
      <div className="field">
        <label htmlFor="ident-upload-input">Add record files</label>
        <input id="ident-upload-input" type="file" accept=".csv,text/csv" multiple data-testid="upload-file-input"
          onChange={(e) => { void add(e.target.files); e.target.value = ''; }} />
      </div>
      {files.length > 0 && (
        <table className="table table-compact" data-testid="upload-records">
          <thead>
            <tr><th>#</th><th>File</th><th>Configuration</th><th>Check</th><th /></tr>
          </thead>
          <tbody>
            {files.map((f, i) => (
              <tr key={`${f.name}-${i}`} data-testid={`upload-record-${i}`}>
                <td>{i + 1}</td>
                <td>{f.name}</td>
                <td>
                  <select aria-label={`configuration of ${f.name}`} value={f.configuration} data-testid={`upload-config-${i}`}
                    onChange={(e) => setFiles((old) => old.map((g, j) => (j === i ? { ...g, configuration: e.target.value } : g)))}>
                    {['1', '2', '3', '4'].map((c) => <option key={c} value={c}>{c}</option>)}
                  </select>
                </td>
                <td data-testid={`upload-check-${i}`}>
                  {f.check.ok ? <span className="badge badge-ok">{f.check.rows} rows</span>
                    : <span className="field-error">{f.check.error}</span>}
                </td>
                <td>
                  <Button small onClick={() => setFiles((old) => old.filter((_, j) => j !== i))}>Remove</Button>
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {serverError && <Alert tone="danger" title="The records were refused" testId="upload-error">{serverError}</Alert>}
      <Button type="submit" variant="primary" disabled={disabled || busy || !ready} data-testid="btn-upload">
        {busy ? 'Sending…' : `Fit ${files.length || ''} record${files.length === 1 ? '' : 's'}`}
      </Button>
    </form>
  );
}
