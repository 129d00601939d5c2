import { liveChangeErrorTitle } from '../../lib/liveChangeError';
import { useEffect, useState, type FormEvent } from 'react';
import { ApiError, errorMessage } from '../../api/client';
import { knee, type LiveFeasibleSet } from '../../api/knee';
import type { SessionRead } from '../../api/types';
import {
  KNEE_LABELS,
  nearestFeasible,
  percentOfScale,
  validateAssistChange,
  type AssistFormErrors,
} from '../../lib/kneeAssist';
import { num } from '../../lib/kneeFormat';
import { Button } from '../Button';
import { Alert, Card } from '../Card';
import { Disclosure } from '../Disclosure';
import { TextField } from '../Field';
import { FeasibleSetDetails, KneeFeasibleSet } from './KneeFeasibleSet';

/** What a session runs with now (the schema's defaults for what an older row does not say). */
function settingsOf(session: SessionRead): { assist_scale: number; delta: number } {
  return { assist_scale: session.assist?.assist_scale ?? 1, delta: session.assist?.delta ?? 0.3 };
}

const levelText = (scale: number) => String(Math.round(scale * 1000) / 10);

export interface LiveAssistCardProps {
  /** An active-assisted knee session. */
  session: SessionRead;
  /** Whether this user may change it now (a carer, the session running). */
  canChange: boolean;
  /** The server's answer to a successful change (the session with its new settings). */
  onApplied: (session: SessionRead) => void;
}

/**
 * Raise or lower a running knee session's assistance: its level (the designed help
 * scaled) or its comfort bound, `PATCH /api/sessions/{id}/gains`, refused outside
 * eq. 36 with the nearest setting inside; and where the gains lie in each band's
 * feasible set.
 */
export function LiveAssistCard({ session, canChange, onApplied }: LiveAssistCardProps) {
  const now = settingsOf(session);
  const [level, setLevel] = useState(levelText(now.assist_scale));
  const [delta, setDelta] = useState(String(now.delta));
  const [dirty, setDirty] = useState(false);
  const [pending, setPending] = useState(false);
  const [errors, setErrors] = useState<AssistFormErrors>({});
  const [refusal, setRefusal] = useState<{ title: string; message: string; nearest: { assist_scale: number; delta: number } | null } | null>(null);
  const [applied, setApplied] = useState<string | null>(null);
  const [sets, setSets] = useState<LiveFeasibleSet | null>(null);
  const [setsError, setSetsError] = useState<string | null>(null);

  // Follow the session's settings (e.g. changed from another console) while nothing is being edited.
  useEffect(() => {
    if (dirty) return;
    setLevel(levelText(now.assist_scale));
    setDelta(String(now.delta));
  }, [now.assist_scale, now.delta, dirty]);

  // The sets at the settings in use: a new δ is a new design, a new level moves the point.
  useEffect(() => {
    const ctrl = new AbortController();
    setSetsError(null);
    knee
      .sessionFeasibleSet(session.id, ctrl.signal)
      .then((r) => setSets(r.feasible_set))
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setSetsError(errorMessage(err));
      });
    return () => ctrl.abort();
  }, [session.id, now.assist_scale, now.delta]);

  const edit = (set: (v: string) => void) => (e: { target: { value: string } }) => {
    set(e.target.value);
    setDirty(true);
    setApplied(null);
    setErrors({});
  };

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    if (pending) return;
    const checked = validateAssistChange(level, delta, now);
    setErrors(checked.errors);
    if (!checked.change) return;
    setPending(true);
    setRefusal(null);
    setApplied(null);
    try {
      const s = await knee.changeAssist(session.id, checked.change);
      const after = settingsOf(s);
      setDirty(false);
      setLevel(levelText(after.assist_scale));
      setDelta(String(after.delta));
      setApplied(`Applied: assistance ${percentOfScale(after.assist_scale)} of the designed help, comfort bound δ ${num(after.delta, 2)}.`);
      onApplied(s);
    } catch (err) {
      const nearest = err instanceof ApiError ? nearestFeasible(err.body) : null;
      setRefusal({ title: liveChangeErrorTitle(err, 'assistance'), message: errorMessage(err), nearest });
    } finally {
      setPending(false);
    }
  };

  const useNearest = () => {
    if (!refusal?.nearest) return;
    setLevel(levelText(refusal.nearest.assist_scale));
    setDelta(String(refusal.nearest.delta));
    setDirty(true);
    setRefusal(null);
  };

  return (
    <Card title="Assistance">
      <p className="assist-now" data-testid="assist-level-now">
        In use: <strong>{percentOfScale(now.assist_scale)}</strong> of the help designed for this patient, comfort
        bound δ <strong>{num(now.delta, 2)}</strong>.
      </p>
      {sets && (
        <p className="muted" data-testid="assist-level-max">
          The most help inside the safe and comfortable settings at this comfort bound: {percentOfScale(sets.max_assist_scale)}.
        </p>
      )}
      {canChange && (
        <form onSubmit={onSubmit} noValidate data-testid="live-assist-form">
          <div className="form-row">
            <TextField
              label={KNEE_LABELS.assist_scale.label}
              hint={KNEE_LABELS.assist_scale.hint}
              unit="%"
              name="assist_level"
              inputMode="decimal"
              data-testid="live-assist-level"
              value={level}
              onChange={edit(setLevel)}
              error={errors.level}
            />
            <TextField
              label={KNEE_LABELS.delta.label}
              hint={KNEE_LABELS.delta.hint}
              name="assist_delta"
              inputMode="decimal"
              data-testid="live-assist-delta"
              value={delta}
              onChange={edit(setDelta)}
              error={errors.delta}
            />
          </div>
          {errors.form && <p className="muted" data-testid="live-assist-unchanged">{errors.form}.</p>}
          {refusal && (
            <Alert tone="danger" title={refusal.title} testId="assist-error">
              {refusal.message}
              {refusal.nearest && (
                <span className="nearest">
                  {' '}
                  <Button small onClick={useNearest} data-testid="btn-assist-use-nearest">
                    Use the nearest setting:{' '}
                    <span data-testid="assist-nearest">
                      assistance {percentOfScale(refusal.nearest.assist_scale)}, δ {num(refusal.nearest.delta, 2)}
                    </span>
                  </Button>
                </span>
              )}
            </Alert>
          )}
          {applied && (
            <Alert tone="info" testId="assist-applied">
              {applied}
            </Alert>
          )}
          <div className="form-actions">
            <Button type="submit" variant="primary" disabled={pending} data-testid="btn-apply-assist">
              {pending ? 'Checking…' : 'Apply assistance'}
            </Button>
          </div>
        </form>
      )}
      {setsError && <p className="muted">Feasible sets not available: {setsError}</p>}
      {sets && <KneeFeasibleSet sets={sets.feasible_sets} testId="live-feasible-set" />}
      {sets && (
        <Disclosure storageKey="knee-live-assist-details" title="Engineering details" testId="live-assist-details">
          <p className="chart-note">
            Design range 0–{num(sets.w_f_rad_s, 1)} rad/s, δ = {num(sets.delta, 3)}, assistance scale s ={' '}
            {num(sets.assist_scale, 2)} (α = 1 + s (α_designed − 1), β = s β_designed); largest scale inside eq. 36:{' '}
            {num(sets.max_assist_scale, 2)}.
          </p>
          <FeasibleSetDetails sets={sets.feasible_sets} bands={sets.bands} />
        </Disclosure>
      )}
    </Card>
  );
}
