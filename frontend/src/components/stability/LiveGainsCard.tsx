import { liveChangeErrorTitle } from '../../lib/liveChangeError';
import { RIG_LABELS } from '../../lib/clinicalLabels';
import { useCallback, useEffect, useState, type FormEvent } from 'react';
import { api, errorMessage } from '../../api/client';
import type { Gains, SessionRead } from '../../api/types';
import { parseNumber } from '../../lib/sessionForm';
import { Button } from '../Button';
import { Alert, Card } from '../Card';
import { TextField } from '../Field';
import { StabilityPanel } from './StabilityPanel';
import { strokeRange } from './stabilityMath';

function numberOf(text: string): number | null {
  const r = parseNumber(text);
  return 'value' in r ? r.value : null;
}

export interface LiveGainsCardProps {
  /** A pneumatic session (its gains are set). */
  session: SessionRead & { gains: Gains };
  /** The server's answer to a successful change (the session with its new gains). */
  onApplied: (session: SessionRead) => void;
}

/**
 * Change a running session's admittance gains on the stability map (the same
 * panel as the New-session page), then `PATCH /api/sessions/{id}/gains`.
 */
export function LiveGainsCard({ session, onApplied }: LiveGainsCardProps) {
  const g = session.gains;
  const [K_ad, setK] = useState(String(g.K_ad_N_per_m));
  const [C_ad, setC] = useState(String(g.C_ad_N_s_per_m));
  const [dirty, setDirty] = useState(false);
  const [pending, setPending] = useState(false);
  const [error, setError] = useState<{ title: string; message: string } | null>(null);
  const [applied, setApplied] = useState<string | null>(null);

  // Follow the session's gains (e.g. changed from another console) while nothing is being edited.
  useEffect(() => {
    if (dirty) return;
    setK(String(g.K_ad_N_per_m));
    setC(String(g.C_ad_N_s_per_m));
  }, [g.K_ad_N_per_m, g.C_ad_N_s_per_m, dirty]);

  const edit = (set: (v: string) => void) => (e: { target: { value: string } }) => {
    set(e.target.value);
    setDirty(true);
    setApplied(null);
  };
  const onMapChange = useCallback((k: number, c: number) => {
    setK(String(k));
    setC(String(c));
    setDirty(true);
    setApplied(null);
  }, []);

  const K = numberOf(K_ad);
  const C = numberOf(C_ad);
  const M = g.M_ad_kg;
  const t = session.trajectory;
  const stroke = strokeRange(t.kind, t.amplitude_m);
  const invalid = K === null || C === null || K < 0 || C < 0;

  const onSubmit = async (e: FormEvent) => {
    e.preventDefault();
    if (K === null || C === null || invalid || pending) return;
    setPending(true);
    setError(null);
    setApplied(null);
    try {
      const s = await api.changeGains(session.id, { K_ad_N_per_m: K, C_ad_N_s_per_m: C, M_ad_kg: M });
      const now = s.gains ?? { K_ad_N_per_m: K, C_ad_N_s_per_m: C, M_ad_kg: M };
      setDirty(false);
      setK(String(now.K_ad_N_per_m));
      setC(String(now.C_ad_N_s_per_m));
      setApplied(`Applied: K_ad ${now.K_ad_N_per_m} N/m, C_ad ${now.C_ad_N_s_per_m} N·s/m.`);
      onApplied(s);
    } catch (err) {
      setError({ title: liveChangeErrorTitle(err, 'gains'), message: errorMessage(err) });
    } finally {
      setPending(false);
    }
  };

  return (
    <Card title="Gains">
      <form onSubmit={onSubmit} noValidate data-testid="live-gains-form">
        <div className="form-row">
          <TextField
            label={RIG_LABELS.K_ad.label}
            hint={RIG_LABELS.K_ad.hint}
            unit="N/m"
            name="K_ad"
            inputMode="decimal"
            data-testid="live-K_ad"
            value={K_ad}
            onChange={edit(setK)}
            error={K === null || K < 0 ? 'Enter a number ≥ 0' : undefined}
          />
          <TextField
            label={RIG_LABELS.C_ad.label}
            hint={RIG_LABELS.C_ad.hint}
            unit="N·s/m"
            name="C_ad"
            inputMode="decimal"
            data-testid="live-C_ad"
            value={C_ad}
            onChange={edit(setC)}
            error={C === null || C < 0 ? 'Enter a number ≥ 0' : undefined}
          />
        </div>
        <StabilityPanel K={K} C={C} M={M} stroke={stroke} onChange={onMapChange} />
        {error && (
          <Alert tone="danger" title={error.title} testId="gains-error">
            {error.message}
          </Alert>
        )}
        {applied && (
          <Alert tone="info" testId="gains-applied">
            {applied}
          </Alert>
        )}
        <div className="form-actions">
          <Button type="submit" variant="primary" disabled={invalid || pending} data-testid="btn-apply-gains">
            {pending ? 'Applying…' : 'Apply gains'}
          </Button>
        </div>
      </form>
    </Card>
  );
}
