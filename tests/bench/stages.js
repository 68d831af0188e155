// Shared by the Node bench (bench.js) and the browser bench page (browser-bench.html).

/** Median / p90 of a list of timings. */
export function stats(xs) {
  const s = [...xs].sort((a, b) => a - b);
  return { median: s[s.length >> 1], p90: s[Math.floor(s.length * 0.9)], n: s.length };
}

/**
 * Runs one frame through tracker -> crop -> AU (int8, then float) and times each stage (ms).
 * Returns null when the frame has no face (no crop or AU to time).
 */
export async function timeStages({ tracker, regressor, floatRegressor, cropSize }, frame, width, height, index) {
  const a = performance.now();
  const f = tracker.process(frame, width, height, index);
  const b = performance.now();
  if (!f.face) return null;
  const c = tracker.crop(cropSize);
  const d = performance.now();
  await regressor.run(c);
  const e = performance.now();
  await floatRegressor.run(c);
  const g = performance.now();
  return { mode: f.mode, track: b - a, crop: d - b, au: e - d, auFloat: g - e };
}
