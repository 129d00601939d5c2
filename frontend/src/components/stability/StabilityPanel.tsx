import { MARGIN_HINT } from '../../lib/clinicalLabels';
import { Disclosure } from '../Disclosure';
import { useEffect, useMemo, useState } from 'react';
import { errorMessage } from '../../api/client';
import {
  stabilityApi,
  type GainCheck,
  type LegImpedance,
  type RootLocus,
  type StabilityMap,
  type StabilityOverrides,
} from '../../api/stability';
import { Alert } from '../Card';
import { RootLocusView } from './RootLocus';
import { StabilityMapView } from './StabilityMap';
import { insideRobust, interpolateRadius, mapAxes, roundGain } from './stabilityMath';
import './stability.css';

/** Wait this long after the last change before asking the server again. */
const DEBOUNCE_MS = 250;

function useDebounced<T>(value: T, ms: number): T {
  const [v, setV] = useState(value);
  useEffect(() => {
    const t = setTimeout(() => setV(value), ms);
    return () => clearTimeout(t);
  }, [value, ms]);
  return v;
}

export interface StabilityPanelProps {
  /** Parsed gains; null while a field does not hold a number. */
  K: number | null;
  C: number | null;
  M: number;
  /** Planned piston range [m]. */
  stroke: [number, number];
  /** The patient's identified leg impedance and its standard errors, when known. */
  leg?: LegImpedance | null;
  legStd?: LegImpedance | null;
  /** The point was moved on the map (already inside the robust region). */
  onChange: (K: number, C: number) => void;
  /** The current map (or null), for the page to clamp typed gains. */
  onMap?: (map: StabilityMap | null) => void;
}

/**
 * Stability region of the admittance gains for this rig, stroke and patient:
 * heat map with the robust region, the live margin, and the root locus.
 */
export function StabilityPanel({ K, C, M, stroke, leg, legStd, onChange, onMap }: StabilityPanelProps) {
  const [rig, setRig] = useState<string | null>(null);
  const [rigError, setRigError] = useState<string | null>(null);
  const [map, setMap] = useState<StabilityMap | null>(null);
  const [mapError, setMapError] = useState<string | null>(null);
  const [loadingMap, setLoadingMap] = useState(false);
  const [locus, setLocus] = useState<RootLocus | null>(null);
  const [check, setCheck] = useState<GainCheck | null>(null);
  const [checkError, setCheckError] = useState<string | null>(null);

  useEffect(() => {
    const ctrl = new AbortController();
    stabilityApi
      .rigs(ctrl.signal)
      .then((r) => setRig(r.rigs[0] ?? null))
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setRigError(errorMessage(err));
      });
    return () => ctrl.abort();
  }, []);

  const overrides: StabilityOverrides | undefined = M > 0 ? { Mad: M } : undefined;
  const axes = mapAxes(K ?? 5000, C ?? 15);
  // Requests are keyed by JSON text so that equal settings do not refetch.
  const mapKey = useDebounced(
    rig === null
      ? null
      : JSON.stringify({ rig, overrides, kad: axes.kad, cad: axes.cad, stroke_range_m: stroke, leg: leg ?? null, leg_std: legStd ?? null }),
    DEBOUNCE_MS,
  );

  useEffect(() => {
    if (mapKey === null) return;
    const ctrl = new AbortController();
    setLoadingMap(true);
    stabilityApi
      .map(JSON.parse(mapKey), ctrl.signal)
      .then((m) => {
        setMap(m);
        setMapError(null);
        onMap?.(m);
      })
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setMapError(errorMessage(err));
      })
      .finally(() => {
        if (!ctrl.signal.aborted) setLoadingMap(false);
      });
    return () => ctrl.abort();
    // onMap is the page's callback; the request depends on mapKey only.
  }, [mapKey]);

  const locusKey = useDebounced(
    rig === null || C === null ? null : JSON.stringify({ rig, overrides, cad: roundGain(C), kad: { lo: 10, hi: 1e6, n: 400 } }),
    DEBOUNCE_MS,
  );
  useEffect(() => {
    if (locusKey === null) return;
    const ctrl = new AbortController();
    stabilityApi
      .rootLocus(JSON.parse(locusKey), ctrl.signal)
      .then(setLocus)
      .catch(() => {
        // The locus is an aid; the map and the check carry the verdict.
      });
    return () => ctrl.abort();
  }, [locusKey]);

  const checkKey = useDebounced(
    rig === null || K === null || C === null
      ? null
      : JSON.stringify({
          rig,
          K_ad_N_per_m: K,
          C_ad_N_s_per_m: C,
          M_ad_kg: M,
          stroke_range_m: stroke,
          leg: leg ?? null,
          leg_std: legStd ?? null,
        }),
    DEBOUNCE_MS,
  );
  useEffect(() => {
    if (checkKey === null) {
      setCheck(null);
      return;
    }
    const ctrl = new AbortController();
    stabilityApi
      .check(JSON.parse(checkKey), ctrl.signal)
      .then((r) => {
        setCheck(r);
        setCheckError(null);
      })
      .catch((err: unknown) => {
        if (!ctrl.signal.aborted) setCheckError(errorMessage(err));
      });
    return () => ctrl.abort();
  }, [checkKey]);

  const nominalRadius = useMemo(
    () => (map && K !== null && C !== null ? interpolateRadius(map, K, C) : null),
    [map, K, C],
  );
  const inside = map !== null && K !== null && C !== null && insideRobust(map, K, C);
  const limit = map?.robust.max_spectral_radius ?? 0.98;

  if (rigError) {
    return (
      <Alert tone="warning" title="Stability map unavailable" testId="stability-error">
        {rigError}
      </Alert>
    );
  }
  return (
    <div className="stability-panel" data-testid="stability-panel">
      <div className="stability-readout" aria-live="polite">
        <div className="stability-margin" data-testid="stability-margin" title={MARGIN_HINT}>
          <span className="label">Stability margin</span>{' '}
          {check ? (
            <>
              <strong data-testid="stability-worst-margin">{check.margin.toFixed(3)}</strong>{' '}
              <span className="sub">
                worst case
                {check.n_cases > 1 ? ` over the planned stroke${leg || legStd ? ' and the leg’s uncertainty' : ''}` : ''}
              </span>
            </>
          ) : (
            <strong>—</strong>
          )}
          <span className="sub stability-hint">{MARGIN_HINT}</span>
        </div>
        <div
          className={`badge ${check ? (check.ok ? 'badge-ok' : 'badge-danger') : 'badge-neutral'}`}
          data-testid="stability-verdict"
        >
          {check ? (check.ok ? 'Stable with margin' : 'Outside the stable region') : inside ? 'Inside the region' : 'Checking…'}
        </div>
      </div>
      {check && !check.ok && (
        <p className="stability-reason" data-testid="stability-check">
          {check.reason}
        </p>
      )}
      {checkError && <p className="field-error">{checkError}</p>}
      {mapError && (
        <Alert tone="warning" title="Could not compute the stability map">
          {mapError}
        </Alert>
      )}
      <div className="stability-views">
        <div className="stability-map-col">
          {map ? (
            <StabilityMapView map={map} K={K} C={C} onChange={onChange} />
          ) : (
            <div className="stability-placeholder">{loadingMap ? 'Computing the stability map…' : 'No map yet'}</div>
          )}
          <ul className="stability-legend">
            <li>
              <span className="swatch swatch-stable" aria-hidden="true" /> stable, darker = more margin
            </li>
            <li>
              <span className="swatch swatch-marginal" aria-hidden="true" /> stable but ρ ≥ {limit}
            </li>
            <li>
              <span className="swatch swatch-unstable" aria-hidden="true" /> unstable
            </li>
            <li>
              <span className="swatch swatch-robust" aria-hidden="true" /> hatched: safe for the whole planned stroke
              {map && map.robust.n_cases > 1 ? ` (k ${Math.round(map.robust.stiffness_range_N_per_m[0] / 100) / 10}–${Math.round(map.robust.stiffness_range_N_per_m[1] / 100) / 10} kN/m)` : ''}
              {leg || legStd ? ' and the leg’s uncertainty' : ''}; faded: outside
            </li>
            <li>
              <span className="swatch swatch-b1" aria-hidden="true" /> boundary 1 (too soft: chatter){' '}
              <span className="swatch swatch-b2" aria-hidden="true" /> boundary 2 (too stiff: oscillation)
            </li>
          </ul>
        </div>
      </div>
      <Disclosure storageKey="stability-engineering" title="Engineering details: spectral radius and root locus" testId="stability-engineering">
        <p className="stability-margin" data-testid="stability-engineering-margin">
          <span className="label">Margin 1 − ρ</span>{' '}
          <strong>{nominalRadius === null ? '—' : (1 - nominalRadius).toFixed(3)}</strong>{' '}
          <span className="sub">nominal, live</span>
          {check && (
            <>
              {' · '}
              <strong>{check.margin.toFixed(3)}</strong>{' '}
              <span className="sub">
                worst case over {check.n_cases > 1 ? `${check.n_cases} cases` : 'this operating point'} (ρ: spectral
                radius of the discrete closed loop, seed 002)
              </span>
            </>
          )}
        </p>
        <div className="stability-locus-col">{locus && <RootLocusView locus={locus} K={K} limit={limit} />}</div>
      </Disclosure>
    </div>
  );
}
