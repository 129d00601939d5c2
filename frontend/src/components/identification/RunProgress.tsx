import { useMemo } from 'react';
import type { Identification } from '../../api/identification';
import { progressText } from '../../lib/identification';
import { TraceChart, type TraceSeries } from './TraceChart';

/** The running identification: a progress bar, what it is doing, and the newest excitation samples. */
export function RunProgress({ row }: { row: Identification }) {
  const p = row.progress ?? null;
  const overall = p ? p.overall : 0;
  const live = p?.live ?? null;
  const chart = useMemo(() => {
    if (!live || live.t_s.length < 2) return null;
    const series: TraceSeries[] = [
      { label: 'displacement [mm]', values: live.displacement_m.map((d) => d * 1000), color: '#0b4fc4', width: 2 },
      { label: 'force [N]', values: live.force_N, color: '#12733a', width: 2, dash: [10, 4], axis: 'right' },
    ];
    return { x: live.t_s, series };
  }, [live]);
  const text = p ? progressText(p) : row.source === 'upload' ? 'Fitting the uploaded records' : 'Starting';
  return (
    <div className="ident-progress" data-testid="ident-progress" data-stage={p?.stage ?? 'running'} data-overall={overall}>
      <div className="ident-progress-track" role="progressbar" aria-label="identification progress"
        aria-valuemin={0} aria-valuemax={100} aria-valuenow={p ? Math.round(overall * 100) : undefined}
        data-testid="ident-progress-bar">
        <div className={p ? 'ident-progress-fill' : 'ident-progress-fill indeterminate'} style={{ width: `${p ? Math.max(2, overall * 100) : 30}%` }} />
      </div>
      <p data-testid="ident-progress-text">
        {text}
        {p && <span className="muted"> · {Math.round(overall * 100)} % of the run</span>}
      </p>
      {chart && live && (
        <>
          <h3>
            Live: record {live.record}, configuration {live.configuration} <span className="muted">(simulated rig, last 4 s)</span>
          </h3>
          <TraceChart x={chart.x} series={chart.series} yLabel="displacement [mm]" rightLabel="force [N]" height={200}
            testId="ident-live-chart" />
        </>
      )}
    </div>
  );
}
