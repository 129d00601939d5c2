import { useEffect, useRef, useState, type FormEvent } from 'react';
import { api } from '../../api/client';
import { identifications, type Identification } from '../../api/identification';
import {
  anglesText,
  DEVICE_DEFAULT_DURATION_S,
  DEVICE_MAX_DURATION_S,
  DEVICE_MIN_DURATION_S,
  FORCE_GAIN_DEFAULT,
  FORCE_GAIN_MAX,
  FORCE_GAIN_MIN,
  identificationRigs,
  isSimulatedRig,
  rigOptionLabel,
  moveItem,
  parseDeviceRunForm,
  runErrorMessage,
  TABLE1,
  TABLE1_LABELS,
  type DeviceRunFormErrors,
  type TableConfiguration,
} from '../../lib/deviceRun';
import { usePolling } from '../../lib/usePolling';
import { Button } from '../Button';
import { Alert, Card } from '../Card';
import { Disclosure } from '../Disclosure';
import { SelectField, TextField } from '../Field';
import { DeviceRunProgress } from './DeviceRunProgress';

/** How often the rig list is refreshed (a rig coming online, or busy). */
const DEVICES_POLL_MS = 5000;

/** The configurations to run, in order: a checkbox each, with its angles, and buttons to move it. */
function ConfigurationPicker({ order, checked, onOrder, onChecked, error }: {
  order: readonly string[];
  checked: ReadonlySet<string>;
  onOrder: (next: string[]) => void;
  onChecked: (label: string, on: boolean) => void;
  error?: string;
}) {
  const running = order.filter((c) => checked.has(c));
  return (
    <fieldset className="device-configs" aria-describedby={error ? 'device-configs-error' : undefined}>
      <legend>Configurations, in the order run</legend>
      <ol className="checklist device-config-list">
        {order.map((label, i) => {
          const on = checked.has(label);
          const place = running.indexOf(label);
          return (
            <li key={label} data-testid={`device-config-${label}`} className={on ? undefined : 'row-inactive'}>
              <label>
                <input type="checkbox" checked={on} onChange={(e) => onChecked(label, e.target.checked)}
                  data-testid={`device-config-check-${label}`} />
                <span className="device-config-place" aria-hidden="true">{on ? `${place + 1}.` : '–'}</span>
                <strong>Configuration {label}</strong>
                <span className="muted">{anglesText(TABLE1[label as TableConfiguration])}</span>
              </label>
              <span className="device-config-move">
                <Button small onClick={() => onOrder(moveItem(order, i, -1))} disabled={i === 0}
                  aria-label={`Move configuration ${label} earlier`}>↑</Button>
                <Button small onClick={() => onOrder(moveItem(order, i, 1))} disabled={i === order.length - 1}
                  aria-label={`Move configuration ${label} later`}>↓</Button>
              </span>
            </li>
          );
        })}
      </ol>
      {error && <span className="field-error" id="device-configs-error" role="alert">{error}</span>}
    </fieldset>
  );
}

/**
 * Seed 003's protocol on a pneumatic rig: per configuration of Table 1 (in the
 * order chosen) the therapist sets the leg, the rig applies a random force on
 * the sole and records the foot's displacement, and the nine joint parameters
 * are fitted from all records so far. While the card's run goes on it shows the
 * steps, the progress, the live signals and Stop.
 */
export function DeviceRunCard({ patientId, run, otherRun, disabled, onStarted, onFollow }: {
  patientId: number;
  /** The device run shown (the page's selected identification when it is one). */
  run: Identification | null;
  /** A device run still going on that is not the one shown. */
  otherRun: Identification | null;
  /** Another identification of this page runs. */
  disabled: boolean;
  onStarted: (row: Identification) => void;
  onFollow: (id: number) => void;
}) {
  const devices = usePolling((signal) => api.listDevices(signal, true), DEVICES_POLL_MS);
  const rigs = identificationRigs(devices.data ?? []);
  const [deviceId, setDeviceId] = useState('');
  const [order, setOrder] = useState<string[]>([...TABLE1_LABELS]);
  const [checked, setChecked] = useState<ReadonlySet<string>>(() => new Set(TABLE1_LABELS));
  const [duration, setDuration] = useState(String(DEVICE_DEFAULT_DURATION_S));
  const [gain, setGain] = useState(String(FORCE_GAIN_DEFAULT));
  const [errors, setErrors] = useState<DeviceRunFormErrors>({});
  const [serverError, setServerError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  const chosen = rigs.some((d) => d.id === deviceId) ? deviceId : (rigs[0]?.id ?? '');
  const chosenRig = rigs.find((d) => d.id === chosen) ?? null;
  const running = run?.status === 'running';
  const runRig = (devices.data ?? []).find((d) => d.id === (run?.result?.device?.device_id ?? chosen)) ?? null;
  // When a run ends the rig is free again (and back in its admittance set-up): refresh at once.
  const wasRunning = useRef(running);
  const { refresh } = devices;
  useEffect(() => {
    if (wasRunning.current && !running) refresh();
    wasRunning.current = running;
  }, [running, refresh]);

  const submit = async (e: FormEvent) => {
    e.preventDefault();
    const parsed = parseDeviceRunForm({ deviceId: chosen, order, checked, duration, gain });
    if (!parsed.ok) {
      setErrors(parsed.errors);
      return;
    }
    setErrors({});
    setBusy(true);
    setServerError(null);
    try {
      onStarted(await identifications.startDeviceRun(patientId, parsed.value));
    } catch (err) {
      setServerError(runErrorMessage(err)); // the form keeps what was entered
      devices.refresh();
    } finally {
      setBusy(false);
    }
  };

  return (
    <Card title="Identify on the rig" className="device-run-card">
      <div data-testid="device-run-card">
        {running && run ? (
          <DeviceRunProgress row={run} simulated={isSimulatedRig(runRig)} />
        ) : (
          <>
            <p className="muted">
              The leg&apos;s joint stiffness, damping and inertia, measured on the pneumatic rig. For each configuration the
              leg is set to the angles shown, the rig pushes the sole with a small random force and records how the foot
              moves (peak about 1 cm); all records so far are then fitted together.
            </p>
            {otherRun && (
              <Alert tone="info" title="A run on the rig is in progress" testId="device-run-elsewhere">
                <Button small onClick={() => onFollow(otherRun.id)} data-testid="btn-follow-device-run">Follow it</Button>
              </Alert>
            )}
            {devices.data && rigs.length === 0 ? (
              <Alert tone="warning" title="No rig can identify now" testId="device-run-no-rig">
                No pneumatic rig with the identification set-up is online. Switch the rig on (or connect it) and this list
                updates by itself.
              </Alert>
            ) : (
              <form onSubmit={(e) => void submit(e)} data-testid="device-run-form" noValidate>
                <div className="form-row">
                  <SelectField label="Rig" value={chosen} onChange={(e) => setDeviceId(e.target.value)} error={errors.device}
                    hint={chosenRig?.busy_session_id ? 'busy with another session' : undefined} data-testid="device-run-device"
                    disabled={!devices.data}>
                    {!devices.data && <option value="">loading…</option>}
                    {rigs.map((d) => (
                      <option key={d.id} value={d.id}>
                        {rigOptionLabel(d)}
                      </option>
                    ))}
                  </SelectField>
                  <TextField label="Duration per configuration" unit="s" inputMode="decimal" value={duration}
                    hint={`${DEVICE_MIN_DURATION_S}–${DEVICE_MAX_DURATION_S} s; the paper records 20 s`}
                    onChange={(e) => setDuration(e.target.value)} error={errors.duration} data-testid="device-run-duration" />
                </div>
                <ConfigurationPicker order={order} checked={checked} onOrder={setOrder} error={errors.configurations}
                  onChecked={(label, on) => setChecked((old) => {
                    const next = new Set(old);
                    if (on) next.add(label);
                    else next.delete(label);
                    return next;
                  })} />
                <Disclosure storageKey="ident-device-run-form-details" title="Engineering details" testId="device-run-form-details">
                  <div className="form-row">
                    <TextField label="Force-loop gain kp" inputMode="decimal" value={gain} onChange={(e) => setGain(e.target.value)}
                      hint={`${FORCE_GAIN_MIN}–${FORCE_GAIN_MAX}; default ${FORCE_GAIN_DEFAULT}. Checked against the loop's stable region on this leg before anything moves.`}
                      error={errors.gain} data-testid="device-run-gain" />
                  </div>
                </Disclosure>
                {serverError && (
                  <Alert tone="danger" title="The run was not started: nothing moved" testId="device-run-error">
                    <span className="preline">{serverError}</span>
                  </Alert>
                )}
                <div className="form-actions">
                  <Button type="submit" variant="primary" disabled={disabled || busy || !chosen} data-testid="btn-start-device-run">
                    {busy ? 'Checking the excitations…' : 'Start identification'}
                  </Button>
                  {devices.error && <span className="field-error">Could not load the rigs: {devices.error}</span>}
                </div>
              </form>
            )}
          </>
        )}
      </div>
    </Card>
  );
}
