// Shared by the Node bench (bench.js) and the browser bench page (browser-bench.js).

/** Median / p90 / mean of a list of timings (ms); nulls when the list is empty. */
export function stats(xs) {
  const s = [...xs].sort((a, b) => a - b);
  if (!s.length) return { median: null, p90: null, mean: null, n: 0 };
  return { median: s[s.length >> 1], p90: s[Math.floor(s.length * 0.9)], mean: s.reduce((a, b) => a + b, 0) / s.length, n: s.length };
}

/**
 * Runs one frame through tracker -> crop -> AU (int8, then float when `floatRegressor` is given)
 * and times each stage (ms). `aus` is the int8 regressor's output (its reused array).
 * Returns null when the frame has no face (no crop or AU to time).
 */
export async function timeStages({ tracker, regressor, floatRegressor, cropSize }, frame, width, height, index) {
  const a = performance.now();
  const f = tracker.process(frame, width, height, index);
  const b = performance.now();
  if (!f.face) return null;
  const c = tracker.crop(cropSize);
  const d = performance.now();
  const aus = await regressor.run(c);
  const e = performance.now();
  if (floatRegressor) await floatRegressor.run(c);
  const g = performance.now();
  return { mode: f.mode, track: b - a, crop: d - b, au: e - d, auFloat: floatRegressor ? g - e : null, aus, frame: f };
}
