/**
 * The x range of a live chart: a fixed-width window that fills from the left,
 * then scrolls with the newest sample. (uPlot's scale `range` callback.)
 */
export function rollingWindow(windowS: number) {
  return (_u: unknown, min: number | null, max: number | null): [number, number] => {
    if (min == null || max == null) return [0, windowS];
    const lo = Math.max(min, max - windowS);
    return [lo, lo + windowS];
  };
}
