import { useCallback, useEffect, useRef, useState, type KeyboardEvent, type PointerEvent } from 'react';
import type { StabilityMap as MapData } from '../../api/stability';
import {
  boundaryCurves,
  clampToRobust,
  gridPosition,
  insideRobust,
  linScale,
  linTicks,
  logScale,
  logTicks,
  radiusColor,
  roundInside,
  shortNumber,
  type Scale,
} from './stabilityMath';

const HEIGHT = 380;
const MARGIN = { left: 72, right: 18, top: 14, bottom: 56 };
const FONT = '15px system-ui, sans-serif';
const LABEL_FONT = '700 15px system-ui, sans-serif';

interface Props {
  map: MapData;
  /** Current gains; null when the fields do not hold a number. */
  K: number | null;
  C: number | null;
  /** Called with gains inside the robust region (clamped), rounded for the form. */
  onChange: (K: number, C: number) => void;
}

interface Geometry {
  width: number;
  x: Scale;
  y: Scale;
  x0: number;
  x1: number;
  y0: number;
  y1: number;
}

function geometry(map: MapData, width: number): Geometry {
  const x0 = MARGIN.left;
  const x1 = width - MARGIN.right;
  const y0 = MARGIN.top;
  const y1 = HEIGHT - MARGIN.bottom;
  return {
    width,
    x0,
    x1,
    y0,
    y1,
    x: logScale(map.kad[0]!, map.kad[map.kad.length - 1]!, x0, x1),
    // C_ad grows upwards.
    y: linScale(map.cad[0]!, map.cad[map.cad.length - 1]!, y1, y0),
  };
}

/** Offscreen image, one pixel per grid point (rows: C_ad from the top down). */
function gridImage(map: MapData, pixel: (i: number, j: number) => [number, number, number, number]): HTMLCanvasElement {
  const nk = map.kad.length;
  const nc = map.cad.length;
  const canvas = document.createElement('canvas');
  canvas.width = nk;
  canvas.height = nc;
  const ctx = canvas.getContext('2d')!;
  const img = ctx.createImageData(nk, nc);
  for (let i = 0; i < nc; i++) {
    const row = (nc - 1 - i) * nk;
    for (let j = 0; j < nk; j++) {
      const [r, g, b, a] = pixel(i, j);
      const o = (row + j) * 4;
      img.data[o] = r;
      img.data[o + 1] = g;
      img.data[o + 2] = b;
      img.data[o + 3] = a;
    }
  }
  ctx.putImageData(img, 0, 0);
  return canvas;
}

function hatch(): CanvasPattern | null {
  const tile = document.createElement('canvas');
  tile.width = 10;
  tile.height = 10;
  const t = tile.getContext('2d')!;
  t.strokeStyle = 'rgba(11, 18, 32, 0.28)';
  t.lineWidth = 1.5;
  t.beginPath();
  t.moveTo(0, 10);
  t.lineTo(10, 0);
  t.stroke();
  return t.createPattern(tile, 'repeat');
}

function draw(canvas: HTMLCanvasElement, map: MapData, g: Geometry, K: number | null, C: number | null) {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(g.width * dpr);
  canvas.height = Math.round(HEIGHT * dpr);
  const ctx = canvas.getContext('2d')!;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, g.width, HEIGHT);
  const nk = map.kad.length;
  const nc = map.cad.length;
  const limit = map.robust.max_spectral_radius;
  // Grid points sit at cell centres: extend the image by half a cell each side, clipped to the plot.
  const cw = (g.x1 - g.x0) / (nk - 1);
  const ch = (g.y1 - g.y0) / (nc - 1);
  const place = (img: HTMLCanvasElement) =>
    ctx.drawImage(img, g.x0 - cw / 2, g.y0 - ch / 2, g.x1 - g.x0 + cw, g.y1 - g.y0 + ch);

  ctx.save();
  ctx.beginPath();
  ctx.rect(g.x0, g.y0, g.x1 - g.x0, g.y1 - g.y0);
  ctx.clip();
  ctx.imageSmoothingEnabled = false;
  place(gridImage(map, (i, j) => [...radiusColor(map.spectral_radius[i]![j]!, limit), 255]));
  // Outside the robust region: faded. Inside: hatched.
  place(gridImage(map, (i, j) => (map.robust.stable[i]![j] ? [0, 0, 0, 0] : [255, 255, 255, 150])));
  const pattern = hatch();
  if (pattern) {
    const layer = document.createElement('canvas');
    layer.width = canvas.width;
    layer.height = canvas.height;
    const l = layer.getContext('2d')!;
    l.setTransform(dpr, 0, 0, dpr, 0, 0);
    l.fillStyle = pattern;
    l.fillRect(g.x0, g.y0, g.x1 - g.x0, g.y1 - g.y0);
    l.globalCompositeOperation = 'destination-in';
    l.imageSmoothingEnabled = false;
    l.drawImage(
      gridImage(map, (i, j) => (map.robust.stable[i]![j] ? [0, 0, 0, 255] : [0, 0, 0, 0])),
      g.x0 - cw / 2,
      g.y0 - ch / 2,
      g.x1 - g.x0 + cw,
      g.y1 - g.y0 + ch,
    );
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(layer, 0, 0);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  }

  // Boundary curves: 1 (real pole, too soft) solid, 2 (complex pair, too stiff) dashed.
  for (const curve of boundaryCurves(map.boundaries)) {
    ctx.strokeStyle = '#0b1220';
    ctx.lineWidth = 3;
    ctx.setLineDash(curve.pole_kind === 'real' ? [] : [10, 6]);
    ctx.beginPath();
    curve.points.forEach(([k, c], n) => {
      const px = g.x.toPx(k);
      const py = g.y.toPx(c);
      if (n === 0) ctx.moveTo(px, py);
      else ctx.lineTo(px, py);
    });
    if (curve.points.length === 1) {
      const [k, c] = curve.points[0]!;
      ctx.arc(g.x.toPx(k), g.y.toPx(c), 2, 0, 2 * Math.PI);
    }
    ctx.stroke();
  }
  ctx.setLineDash([]);
  ctx.restore();

  // Frame and axes.
  ctx.strokeStyle = '#0b1220';
  ctx.lineWidth = 1;
  ctx.strokeRect(g.x0, g.y0, g.x1 - g.x0, g.y1 - g.y0);
  ctx.fillStyle = '#0b1220';
  ctx.font = FONT;
  ctx.textAlign = 'center';
  ctx.textBaseline = 'top';
  for (const t of logTicks(map.kad[0]!, map.kad[nk - 1]!)) {
    const px = g.x.toPx(t.value);
    ctx.beginPath();
    ctx.moveTo(px, g.y1);
    ctx.lineTo(px, g.y1 + (t.major ? 7 : 4));
    ctx.stroke();
    if (t.major || logTicks(map.kad[0]!, map.kad[nk - 1]!).length <= 9) ctx.fillText(shortNumber(t.value), px, g.y1 + 9);
  }
  ctx.textAlign = 'right';
  ctx.textBaseline = 'middle';
  for (const v of linTicks(map.cad[0]!, map.cad[nc - 1]!, 5)) {
    const py = g.y.toPx(v);
    ctx.beginPath();
    ctx.moveTo(g.x0 - 6, py);
    ctx.lineTo(g.x0, py);
    ctx.stroke();
    ctx.fillText(shortNumber(v), g.x0 - 9, py);
  }
  ctx.font = LABEL_FONT;
  ctx.textAlign = 'center';
  ctx.textBaseline = 'bottom';
  ctx.fillText('K_ad stiffness [N/m], log scale', (g.x0 + g.x1) / 2, HEIGHT - 4);
  ctx.save();
  ctx.translate(18, (g.y0 + g.y1) / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textBaseline = 'middle';
  ctx.fillText('C_ad damping [N·s/m]', 0, 0);
  ctx.restore();

  // The current gains.
  if (K !== null && C !== null && K > 0) {
    const px = Math.min(g.x1, Math.max(g.x0, g.x.toPx(K)));
    const py = Math.min(g.y1, Math.max(g.y0, g.y.toPx(C)));
    const inside = insideRobust(map, K, C);
    ctx.strokeStyle = 'rgba(11, 18, 32, 0.55)';
    ctx.setLineDash([4, 4]);
    ctx.beginPath();
    ctx.moveTo(px, g.y0);
    ctx.lineTo(px, g.y1);
    ctx.moveTo(g.x0, py);
    ctx.lineTo(g.x1, py);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.arc(px, py, 10, 0, 2 * Math.PI);
    ctx.fillStyle = inside ? '#ffffff' : '#d01920';
    ctx.fill();
    ctx.lineWidth = 3;
    ctx.strokeStyle = '#0b1220';
    ctx.stroke();
    if (!inside) {
      ctx.fillStyle = '#ffffff';
      ctx.font = LABEL_FONT;
      ctx.textAlign = 'center';
      ctx.textBaseline = 'middle';
      ctx.fillText('!', px, py + 1);
    }
  }
}

/**
 * Heat map of the spectral radius over (K_ad, C_ad) with the boundary curves
 * and the robust region (hatched; outside it faded). The gain point can be
 * dragged (or moved with the arrow keys) only inside the robust region.
 */
export function StabilityMapView({ map, K, C, onChange }: Props) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const canvasRef = useRef<HTMLCanvasElement>(null);
  const [width, setWidth] = useState(640);
  const dragging = useRef(false);

  useEffect(() => {
    const el = wrapRef.current;
    if (!el) return;
    const ro = new ResizeObserver((entries) => {
      const w = Math.floor(entries[0]?.contentRect.width ?? 640);
      if (w > 0) setWidth(Math.max(320, w));
    });
    ro.observe(el);
    return () => ro.disconnect();
  }, []);

  useEffect(() => {
    if (canvasRef.current) draw(canvasRef.current, map, geometry(map, width), K, C);
  }, [map, width, K, C]);

  const moveTo = useCallback(
    (k: number, c: number) => {
      const kad = map.kad;
      const cad = map.cad;
      // Inside the map first, then inside the robust region.
      const kk = Math.min(kad[kad.length - 1]!, Math.max(kad[0]!, k));
      const cc = Math.min(cad[cad.length - 1]!, Math.max(cad[0]!, c));
      const target = clampToRobust(map, kk, cc);
      if (!target) return;
      const r = roundInside(map, target.K, target.C);
      onChange(r.K, r.C);
    },
    [map, onChange],
  );

  const fromEvent = (e: PointerEvent<HTMLCanvasElement>) => {
    const rect = e.currentTarget.getBoundingClientRect();
    const g = geometry(map, width);
    moveTo(g.x.fromPx(e.clientX - rect.left), g.y.fromPx(e.clientY - rect.top));
  };

  const onKeyDown = (e: KeyboardEvent<HTMLCanvasElement>) => {
    if (K === null || C === null) return;
    const kStep = map.kad.length > 1 ? map.kad[1]! / map.kad[0]! : 1.05;
    const cStep = map.cad.length > 1 ? map.cad[1]! - map.cad[0]! : 1;
    const moves: Record<string, [number, number]> = {
      ArrowLeft: [K / kStep, C],
      ArrowRight: [K * kStep, C],
      ArrowUp: [K, C + cStep],
      ArrowDown: [K, Math.max(0, C - cStep)],
    };
    const m = moves[e.key];
    if (!m) return;
    e.preventDefault();
    moveTo(m[0], m[1]);
  };

  const pos = K !== null && C !== null ? gridPosition(map, K, C) : null;
  const inside = K !== null && C !== null && insideRobust(map, K, C);
  return (
    <div ref={wrapRef} className="stability-map">
      <canvas
        ref={canvasRef}
        style={{ width: `${width}px`, height: `${HEIGHT}px` }}
        tabIndex={0}
        role="img"
        aria-label={
          `Stability map of K_ad against C_ad. ` +
          (K !== null && C !== null
            ? `Current gains K_ad ${shortNumber(K)} N/m, C_ad ${shortNumber(C)} N·s/m, ${inside ? 'inside' : 'outside'} the stable region. `
            : '') +
          'Drag the point or use the arrow keys to move it inside the region.'
        }
        data-testid="stability-map"
        data-k={K ?? ''}
        data-c={C ?? ''}
        data-inside={inside ? 'true' : 'false'}
        data-on-map={pos ? 'true' : 'false'}
        onPointerDown={(e) => {
          dragging.current = true;
          e.currentTarget.setPointerCapture(e.pointerId);
          fromEvent(e);
        }}
        onPointerMove={(e) => {
          if (dragging.current) fromEvent(e);
        }}
        onPointerUp={(e) => {
          dragging.current = false;
          e.currentTarget.releasePointerCapture(e.pointerId);
        }}
        onPointerCancel={() => {
          dragging.current = false;
        }}
        onKeyDown={onKeyDown}
      />
    </div>
  );
}
