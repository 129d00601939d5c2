import { useEffect, useRef, useState } from 'react';
import type { RootLocus as LocusData } from '../../api/stability';
import { linScale, shortNumber } from './stabilityMath';

const VIEW = 1.6; // |re|, |im| shown
const FONT = '14px system-ui, sans-serif';

/** Index of the sweep sample nearest to K (log distance). */
export function nearestSample(kad: number[], K: number): number {
  let best = 0;
  let bestD = Infinity;
  kad.forEach((k, j) => {
    const d = Math.abs(Math.log(k / K));
    if (d < bestD) {
      bestD = d;
      best = j;
    }
  });
  return best;
}

function sweepColour(t: number): string {
  // Purple (small K_ad) to amber (large K_ad); the legend says which is which.
  const a = [107, 63, 212];
  const b = [208, 106, 0];
  const c = a.map((v, i) => Math.round(v + (b[i]! - v) * t));
  return `rgb(${c[0]}, ${c[1]}, ${c[2]})`;
}

function draw(canvas: HTMLCanvasElement, size: number, locus: LocusData, K: number | null, limit: number) {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(size * dpr);
  canvas.height = Math.round(size * dpr);
  const ctx = canvas.getContext('2d')!;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, size, size);
  const pad = 28;
  const x = linScale(-VIEW, VIEW, pad, size - pad);
  const y = linScale(-VIEW, VIEW, size - pad, pad);
  const r = (v: number) => (v / (2 * VIEW)) * (size - 2 * pad);

  ctx.strokeStyle = '#8a94a6';
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(x.toPx(-VIEW), y.toPx(0));
  ctx.lineTo(x.toPx(VIEW), y.toPx(0));
  ctx.moveTo(x.toPx(0), y.toPx(-VIEW));
  ctx.lineTo(x.toPx(0), y.toPx(VIEW));
  ctx.stroke();
  // The unit circle (stability limit) and the required margin.
  ctx.strokeStyle = '#0b1220';
  ctx.lineWidth = 2.5;
  ctx.beginPath();
  ctx.arc(x.toPx(0), y.toPx(0), r(1), 0, 2 * Math.PI);
  ctx.stroke();
  ctx.setLineDash([5, 5]);
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  ctx.arc(x.toPx(0), y.toPx(0), r(limit), 0, 2 * Math.PI);
  ctx.stroke();
  ctx.setLineDash([]);

  const n = locus.kad.length;
  ctx.save();
  ctx.beginPath();
  ctx.rect(pad, pad, size - 2 * pad, size - 2 * pad);
  ctx.clip();
  locus.poles.forEach((poles, j) => {
    ctx.fillStyle = sweepColour(n > 1 ? j / (n - 1) : 0);
    for (const [re, im] of poles) {
      ctx.beginPath();
      ctx.arc(x.toPx(re), y.toPx(im), 1.8, 0, 2 * Math.PI);
      ctx.fill();
    }
  });
  if (K !== null && K > 0 && n > 0) {
    const j = nearestSample(locus.kad, K);
    ctx.strokeStyle = '#0b1220';
    ctx.lineWidth = 3;
    for (const [re, im] of locus.poles[j]!) {
      const px = x.toPx(re);
      const py = y.toPx(im);
      ctx.beginPath();
      ctx.moveTo(px - 7, py - 7);
      ctx.lineTo(px + 7, py + 7);
      ctx.moveTo(px - 7, py + 7);
      ctx.lineTo(px + 7, py - 7);
      ctx.stroke();
    }
  }
  ctx.restore();
  ctx.fillStyle = '#0b1220';
  ctx.font = FONT;
  ctx.textAlign = 'left';
  ctx.textBaseline = 'top';
  ctx.fillText('Im z', x.toPx(0) + 4, 4);
  ctx.textAlign = 'right';
  ctx.textBaseline = 'bottom';
  ctx.fillText('Re z', size - 4, y.toPx(0) - 4);
  ctx.textAlign = 'left';
  ctx.fillText('|z| = 1', x.toPx(0.72) , y.toPx(-0.72) + 18);
}

interface Props {
  locus: LocusData;
  K: number | null;
  /** Required spectral radius (dashed circle). */
  limit: number;
}

/**
 * Root locus in the z plane: the closed-loop poles as K_ad sweeps (purple to
 * amber), the unit circle and the margin circle, and the poles of the current
 * K_ad as crosses.
 */
export function RootLocusView({ locus, K, limit }: Props) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const canvasRef = useRef<HTMLCanvasElement>(null);
  const [size, setSize] = useState(360);

  useEffect(() => {
    const el = wrapRef.current;
    if (!el) return;
    const ro = new ResizeObserver((entries) => {
      const w = Math.floor(entries[0]?.contentRect.width ?? 360);
      if (w > 0) setSize(Math.max(240, Math.min(420, w)));
    });
    ro.observe(el);
    return () => ro.disconnect();
  }, []);

  useEffect(() => {
    if (canvasRef.current) draw(canvasRef.current, size, locus, K, limit);
  }, [locus, K, limit, size]);

  const offScale = locus.spectral_radius.filter((rho) => rho > VIEW).length;
  const j = K !== null && K > 0 ? nearestSample(locus.kad, K) : null;
  return (
    <div ref={wrapRef} className="root-locus" data-testid="root-locus">
      <canvas
        ref={canvasRef}
        style={{ width: `${size}px`, height: `${size}px` }}
        role="img"
        aria-label={`Root locus at C_ad ${shortNumber(locus.cad)} N·s/m as K_ad sweeps from ${shortNumber(locus.kad[0] ?? 0)} to ${shortNumber(locus.kad[locus.kad.length - 1] ?? 0)} N/m`}
        data-dominant-radius={j !== null ? locus.spectral_radius[j] : ''}
      />
      <p className="chart-note">
        Poles as K_ad sweeps {shortNumber(locus.kad[0] ?? 0)} → {shortNumber(locus.kad[locus.kad.length - 1] ?? 0)} N/m
        (<span className="swatch swatch-sweep-lo" aria-hidden="true" /> low to{' '}
        <span className="swatch swatch-sweep-hi" aria-hidden="true" /> high) at C_ad = {shortNumber(locus.cad)} N·s/m; ×: the
        current K_ad. Crosses the unit circle at{' '}
        {locus.crossings.length
          ? locus.crossings
              .map((c) => `${shortNumber(c.kad)} N/m (${c.pole_kind === 'real' ? 'real pole' : 'complex pair'})`)
              .join(', ')
          : 'no K_ad in the sweep'}
        .{offScale > 0 && ` At ${offScale} of ${locus.kad.length} values a pole lies beyond |z| = ${VIEW} (not drawn).`}
      </p>
    </div>
  );
}
