// The AU 1€ smoother: removes jitter from a still face, follows a real change, resets cleanly.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { AuSmoother } from '../web/src/auFilter.js';

function noisy(seed) {
  return () => ((seed = (seed * 1664525 + 1013904223) >>> 0) / 2 ** 32 - 0.5);
}

test('smoothing cuts frame-to-frame jitter on a still face', () => {
  const s = new AuSmoother();
  const r = noisy(5);
  let rawJitter = 0, outJitter = 0, prevRaw = null, prevOut = null;
  for (let i = 0; i < 300; i++) {
    const raw = new Float32Array(24).map(() => 0.3 + 0.05 * r());
    const out = Float32Array.from(s.filter(raw, (i * 1000) / 30));
    if (prevRaw) {
      for (let k = 0; k < 24; k++) {
        rawJitter += Math.abs(raw[k] - prevRaw[k]);
        outJitter += Math.abs(out[k] - prevOut[k]);
      }
    }
    prevRaw = raw;
    prevOut = out;
  }
  assert.ok(outJitter < rawJitter * 0.3, `jitter ${outJitter} vs raw ${rawJitter}`);
  assert.ok(Math.abs(prevOut[0] - 0.3) < 0.03, 'stays on the signal');
});

test('a blink (fast step) still comes through within a few frames, and reset forgets history (times in ms)', () => {
  const s = new AuSmoother();
  const v = new Float32Array(24);
  for (let i = 0; i < 30; i++) s.filter(v, (i * 1000) / 30);
  v[0] = 1;
  let out;
  for (let i = 30; i < 34; i++) out = s.filter(v, (i * 1000) / 30);
  assert.ok(out[0] > 0.6, `after 4 frames the blink is at ${out[0]}`);
  s.reset();
  v[0] = 0.2;
  assert.ok(Math.abs(s.filter(v, 5000)[0] - 0.2) < 1e-6, 'first value after reset passes through');
  // Non-increasing timestamps restart the filter instead of producing NaN.
  assert.ok(Number.isFinite(s.filter(v, 5000)[0]) && Number.isFinite(s.filter(v, 4000)[0]));
});

test('our 1€ filter gives the reference implementation\'s output (the `1eurofilter` package)', async () => {
  const { OneEuroFilter: Reference } = (await import('1eurofilter')).default ?? (await import('1eurofilter'));
  const { OneEuroFilter } = await import('../web/src/oneEuroFilter.js');
  const ours = new OneEuroFilter(3, { minCutoff: 0.2, beta: 4, dCutoff: 1, fps: 30 });
  const refs = [0, 1, 2].map(() => new Reference(30, 0.2, 4, 1));
  const r = noisy(11);
  for (let i = 0; i < 500; i++) {
    const t = i / 30 + (i % 7) * 0.002; // uneven frame times
    const v = [Math.sin(i / 9) + 0.1 * r(), i > 250 ? 1 : 0, 0.5 * r()];
    const out = ours.filter(v, t);
    for (let k = 0; k < 3; k++) assert.ok(Math.abs(out[k] - refs[k].filter(v[k], t)) < 1e-6, `frame ${i} channel ${k}`);
    if (i === 300) { ours.reset(); refs.forEach((f) => f.reset()); }
  }
});
