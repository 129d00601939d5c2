import { RIG_LABELS, cycleEvery } from '../lib/clinicalLabels';
import { useCallback, useEffect, useRef, useState, type FormEvent } from 'react';
import { useNavigate, useSearchParams } from 'react-router-dom';
import { ApiError, api, errorMessage } from '../api/client';
import { SESSION_MODES, TRAJECTORY_KINDS, type Device } from '../api/types';
import { Button } from '../components/Button';
import { Alert, Card } from '../components/Card';
import { SelectField, TextField } from '../components/Field';
import { KneeSettingsFields } from '../components/knee/KneeSettingsFields';
import { StabilityPanel } from '../components/stability/StabilityPanel';
import { identifications } from '../api/identification';
import type { LegImpedance } from '../api/stability';
import { latestIdentifiedLeg } from '../lib/identifiedLeg';
import { clampToRobust, roundInside, strokeRange } from '../components/stability/stabilityMath';
import type { StabilityMap } from '../api/stability';
import {
  DEFAULT_SESSION_FORM,
  MAX_AMPLITUDE_M,
  parseNumber,
  validateSessionForm,
  type SessionFormErrors,
  type SessionFormField,
  type SessionFormValues,
} from '../lib/sessionForm';
import { DEFAULT_KNEE_FORM, validateKneeForm, type KneeFormErrors, type KneeFormField, type KneeFormValues } from '../lib/kneeSessionForm';
import { DEFAULT_CABLE_FORM, validateCableForm, type CableFormErrors, type CableFormField, type CableFormValues } from '../lib/cableSessionForm';
import { CableCalibrationState, CableSettingsFields } from '../components/cable/CableSettingsFields';
import { calibrations, type CableCalibration } from '../api/calibration';
import { currentCalibration } from '../lib/calibration';
import type { Limits } from '../api/recordTypes';
import { useActiveSessions } from '../session/ActiveSessions';
import { KIND_NAMES, SESSION_KINDS } from '../lib/sessionKinds';

function serverErrorTitle(err: unknown): string {
  if (!(err instanceof ApiError)) return 'Could not start the session';
  switch (err.status) {
    case 0:
      return 'Server not reachable';
    case 404:
      return 'Device not found (404)';
    case 409:
      return 'Device is busy (409)';
    case 422:
      return 'The server rejected the settings (422)';
    default:
      return `Could not start the session (${err.status})`;
  }
}

/**
 * The form of a new session for ``patientId`` (null: none chosen yet, and nothing can
 * start); ``patientLimits`` are the patient's, for what a blank range of motion means.
 */
export function NewSessionPage({ patientId, patientLimits }: { patientId: number | null; patientLimits: Limits | null }) {
  const [params] = useSearchParams();
  const navigate = useNavigate();
  const { update } = useActiveSessions();
  const [values, setValues] = useState<SessionFormValues>(() => ({
    ...DEFAULT_SESSION_FORM,
    device_id: params.get('device') ?? '',
  }));
  const [errors, setErrors] = useState<SessionFormErrors>({});
  const [serverError, setServerError] = useState<{ title: string; message: string } | null>(null);
  const [submitting, setSubmitting] = useState(false);
  const [devices, setDevices] = useState<Device[] | null>(null);
  const [devicesError, setDevicesError] = useState<string | null>(null);
  const alertRef = useRef<HTMLDivElement>(null);
  // The stability map of the current settings: typed gains are clamped to its robust region.
  const stabilityMap = useRef<StabilityMap | null>(null);
  const [clampNote, setClampNote] = useState<string | null>(null);
  // The knee exoskeleton's settings (kept while switching modes or devices).
  const [kneeValues, setKneeValues] = useState<KneeFormValues>(DEFAULT_KNEE_FORM);
  const [kneeErrors, setKneeErrors] = useState<KneeFormErrors>({});
  // The cable robot's settings, and the patient's calibration they depend on.
  const [cableValues, setCableValues] = useState<CableFormValues>(DEFAULT_CABLE_FORM);
  const [cableErrors, setCableErrors] = useState<CableFormErrors>({});
  const [calibration, setCalibration] = useState<{ loaded: boolean; current: CableCalibration | null }>({
    loaded: false,
    current: null,
  });

  // The patient's latest identified leg: the map's robust region covers it within
  // ±2 standard errors, as the backend's check at start does.
  const [identifiedLeg, setIdentifiedLeg] = useState<{ leg: LegImpedance; std: LegImpedance } | null>(null);
  useEffect(() => {
    setIdentifiedLeg(null);
    if (patientId === null) return;
    const ctrl = new AbortController();
    identifications
      .list(patientId, ctrl.signal)
      .then((list) => setIdentifiedLeg(latestIdentifiedLeg(list)))
      .catch(() => undefined); // no history (or no access): the rig profile's leg
    return () => ctrl.abort();
  }, [patientId]);

  // One load is enough here; the Devices page is the live view.
  useEffect(() => {
    const ctrl = new AbortController();
    api
      .listDevices(ctrl.signal)
      .then((list) => {
        setDevices(list);
        // Pick the only candidate automatically if nothing was chosen yet.
        const candidates = list.filter((d) => d.online && SESSION_KINDS.has(d.kind));
        setValues((v) => (v.device_id || candidates.length !== 1 ? v : { ...v, device_id: candidates[0]!.id }));
      })
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setDevicesError(errorMessage(err));
      });
    return () => ctrl.abort();
  }, []);

  useEffect(() => {
    if (serverError) alertRef.current?.focus();
  }, [serverError]);

  const set = (field: SessionFormField) => (e: { target: { value: string } }) => {
    const value = e.target.value;
    setValues((v) => ({ ...v, [field]: value }));
    // Clear a field's message as soon as it is edited; re-checked on submit.
    setErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
  };

  const numberOf = (text: string): number | null => {
    const r = parseNumber(text);
    return 'value' in r ? r.value : null;
  };
  const K = numberOf(values.K_ad);
  const C = numberOf(values.C_ad);
  const M = numberOf(values.M_ad) ?? 0;
  const amplitude = numberOf(values.amplitude_m);
  const stroke = strokeRange(values.trajectory_kind, amplitude ?? 0);

  // Dragged on the map: already inside the robust region.
  const onMapChange = useCallback((k: number, c: number) => {
    setValues((v) => ({ ...v, K_ad: String(k), C_ad: String(c) }));
    setErrors((errs) => (errs.K_ad || errs.C_ad ? { ...errs, K_ad: undefined, C_ad: undefined } : errs));
    setClampNote(null);
  }, []);
  const onMap = useCallback((map: StabilityMap | null) => {
    stabilityMap.current = map;
  }, []);

  /** Move typed gains into the robust region; true if they had to move. */
  const clampGains = (): boolean => {
    const map = stabilityMap.current;
    const k = numberOf(values.K_ad);
    const c = numberOf(values.C_ad);
    if (!map || k === null || c === null || k < 0 || c < 0) return false;
    const target = clampToRobust(map, k, c);
    if (!target || !target.clamped) return false;
    const r = roundInside(map, target.K, target.C);
    setValues((v) => ({ ...v, K_ad: String(r.K), C_ad: String(r.C) }));
    setClampNote(
      `K_ad ${k} N/m, C_ad ${c} N·s/m is outside the stable region for this stroke; moved to the nearest setting inside it.`,
    );
    return true;
  };

  const chosenKind = (devices ?? []).find((d) => d.id === values.device_id)?.kind ?? null;
  const isKnee = chosenKind === 'knee_exo';
  const isCable = chosenKind === 'cable';
  const setCable = (field: CableFormField, value: string) => {
    setCableValues((v) => ({ ...v, [field]: value }));
    setCableErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
  };

  // A cable session: the patient's calibration (tau_m) or the way to make one.
  useEffect(() => {
    if (!isCable || patientId === null) return;
    const ctrl = new AbortController();
    setCalibration({ loaded: false, current: null });
    calibrations
      .list(patientId, ctrl.signal)
      .then((rows) => setCalibration({ loaded: true, current: currentCalibration(rows) }))
      .catch(() => {
        if (!ctrl.signal.aborted) setCalibration({ loaded: true, current: null });
      });
    return () => ctrl.abort();
  }, [isCable, patientId]);
  const setKnee = (field: KneeFormField, value: string) => {
    setKneeValues((v) => ({ ...v, [field]: value }));
    setKneeErrors((errs) => (errs[field] ? { ...errs, [field]: undefined } : errs));
  };

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    let request;
    if (isKnee) {
      const checked = validateKneeForm(values.device_id, values.mode, kneeValues);
      setKneeErrors(checked.errors);
      setErrors(checked.errors.device_id ? { device_id: checked.errors.device_id } : {});
      request = checked.request;
    } else if (isCable) {
      const checked = validateCableForm(values.device_id, values.mode, cableValues);
      setCableErrors(checked.errors);
      setErrors(checked.errors.device_id ? { device_id: checked.errors.device_id } : {});
      request = checked.request;
    } else {
      // Gains outside the region are moved in first; the therapist sees them before starting.
      if (clampGains()) return;
      const checked = validateSessionForm(values);
      setErrors(checked.errors);
      request = checked.request;
    }
    if (!request) return;
    if (patientId === null) {
      setServerError({ title: 'Choose a patient first', message: 'Every session belongs to a patient; their limits apply to it.' });
      return;
    }
    request = { ...request, patient_id: patientId };
    setSubmitting(true);
    setServerError(null);
    try {
      const session = await api.createSession(request);
      update(session);
      navigate(`/session/${encodeURIComponent(session.id)}`);
    } catch (err) {
      setServerError({ title: serverErrorTitle(err), message: errorMessage(err) });
      setSubmitting(false);
    }
  };

  const online = (devices ?? []).filter((d) => d.online && SESSION_KINDS.has(d.kind));
  // Keep a device chosen via the URL selectable even if it is not listed as online.
  const chosenMissing = values.device_id !== '' && !online.some((d) => d.id === values.device_id);

  return (
    <>
      <div className="page-header">
        <h1>New session</h1>
      </div>
      <div className="form">
        {serverError && (
          <div ref={alertRef} tabIndex={-1} className="alert-anchor">
            <Alert tone="danger" title={serverError.title} testId="form-error">
              {serverError.message}
            </Alert>
          </div>
        )}
        {devicesError && (
          <Alert tone="warning" title="Could not load the device list">
            {devicesError}
          </Alert>
        )}
        <Card>
          <form onSubmit={onSubmit} noValidate data-testid="session-form">
            <fieldset>
              <legend>Device and mode</legend>
              <div className="form-row">
                <SelectField
                  label="Device"
                  name="device_id"
                  data-testid="field-device"
                  value={values.device_id}
                  onChange={set('device_id')}
                  error={errors.device_id}
                  hint={devices !== null && online.length === 0 ? 'No device is online.' : undefined}
                >
                  <option value="">{devices === null && !devicesError ? 'Loading…' : 'Choose a device'}</option>
                  {online.map((d) => (
                    <option key={d.id} value={d.id}>
                      {d.id} · {KIND_NAMES[d.kind] ?? d.kind}
                      {d.busy_session_id ? ' (busy)' : ''}
                    </option>
                  ))}
                  {chosenMissing && (
                    <option value={values.device_id}>
                      {values.device_id} {devices === null ? '' : '(not online)'}
                    </option>
                  )}
                </SelectField>
                <SelectField
                  label="Mode"
                  name="mode"
                  data-testid="field-mode"
                  value={values.mode}
                  onChange={set('mode')}
                >
                  {SESSION_MODES.map((m) => (
                    <option key={m} value={m}>
                      {m}
                    </option>
                  ))}
                </SelectField>
              </div>
            </fieldset>

            {/* Nothing device-specific until the device's kind is known: the pneumatic
                part would start a stability map for nothing (and it is heavy). */}
            {devices === null && devicesError === null ? (
              <p className="muted" data-testid="settings-loading">
                Loading the devices…
              </p>
            ) : isKnee ? (
              <KneeSettingsFields
                mode={values.mode}
                values={kneeValues}
                errors={kneeErrors}
                onChange={setKnee}
                deviceId={values.device_id}
              />
            ) : isCable ? (
              <>
                <CableCalibrationState
                  patientId={patientId}
                  mode={values.mode}
                  current={calibration.current}
                  loaded={calibration.loaded || patientId === null}
                />
                <CableSettingsFields
                  mode={values.mode}
                  values={cableValues}
                  errors={cableErrors}
                  limits={patientLimits}
                  onChange={setCable}
                />
              </>
            ) : (
              <>
            <fieldset>
              <legend>How the rig responds (admittance gains)</legend>
              <div className="form-row">
                <TextField
                  label={RIG_LABELS.K_ad.label}
                  hint={RIG_LABELS.K_ad.hint}
                  unit="N/m"
                  name="K_ad"
                  inputMode="decimal"
                  data-testid="field-K_ad"
                  value={values.K_ad}
                  onChange={set('K_ad')}
                  onBlur={clampGains}
                  error={errors.K_ad}
                />
                <TextField
                  label={RIG_LABELS.C_ad.label}
                  hint={RIG_LABELS.C_ad.hint}
                  unit="N·s/m"
                  name="C_ad"
                  inputMode="decimal"
                  data-testid="field-C_ad"
                  value={values.C_ad}
                  onChange={set('C_ad')}
                  onBlur={clampGains}
                  error={errors.C_ad}
                />
                <TextField
                  label={RIG_LABELS.M_ad.label}
                  hint={RIG_LABELS.M_ad.hint}
                  unit="kg"
                  name="M_ad"
                  inputMode="decimal"
                  data-testid="field-M_ad"
                  value={values.M_ad}
                  onChange={set('M_ad')}
                  error={errors.M_ad}
                />
              </div>
              {clampNote && (
                <p className="stability-clamp-note" role="status" data-testid="stability-clamp-note">
                  {clampNote}
                </p>
              )}
              <StabilityPanel
                K={K}
                C={C}
                M={M}
                stroke={stroke}
                leg={identifiedLeg?.leg ?? null}
                legStd={identifiedLeg?.std ?? null}
                onChange={onMapChange}
                onMap={onMap}
              />
            </fieldset>

            <fieldset>
              <legend>Trajectory</legend>
              <div className="form-row">
                <SelectField
                  label="Kind"
                  name="trajectory_kind"
                  data-testid="field-trajectory-kind"
                  value={values.trajectory_kind}
                  onChange={set('trajectory_kind')}
                >
                  {TRAJECTORY_KINDS.map((k) => (
                    <option key={k} value={k}>
                      {k}
                    </option>
                  ))}
                </SelectField>
                <TextField
                  label={RIG_LABELS.amplitude.label}
                  unit="m"
                  name="amplitude_m"
                  inputMode="decimal"
                  data-testid="field-amplitude"
                  value={values.amplitude_m}
                  onChange={set('amplitude_m')}
                  error={errors.amplitude_m}
                  hint={`${RIG_LABELS.amplitude.hint} Between −${MAX_AMPLITUDE_M} and ${MAX_AMPLITUDE_M} m.`}
                />
                {values.trajectory_kind === 'sine' && (
                  <TextField
                    label={RIG_LABELS.frequency.label}
                    hint={cycleEvery(Number(values.frequency_hz)) ?? RIG_LABELS.frequency.hint}
                    unit="Hz"
                    name="frequency_hz"
                    inputMode="decimal"
                    data-testid="field-frequency"
                    value={values.frequency_hz}
                    onChange={set('frequency_hz')}
                    error={errors.frequency_hz}
                  />
                )}
              </div>
            </fieldset>

              </>
            )}

            <div className="form-actions">
              <Button type="submit" variant="primary" disabled={submitting} data-testid="btn-start-session">
                {submitting ? 'Starting…' : 'Start session'}
              </Button>
            </div>
          </form>
        </Card>
      </div>
    </>
  );
}
