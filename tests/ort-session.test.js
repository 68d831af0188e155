// The shipped ONNX models come with onnxruntime's graph optimisations baked in
// (models/tools/ort_optimize.py), and web/src/ortSession.js opens such a file with optimisation
// off: a faster cold start. Pinned here: both shipped models carry the mark (a rebuild that skips
// the step fails), other models do not and are optimised at load, and a marked model gives the same
// outputs opened either way.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import * as ort from 'onnxruntime-web/wasm';
import { isPreoptimized, sessionOptions, createOrtSession, PREOPTIMIZED_KEY } from '../web/src/ortSession.js';
import { AU_MODEL_URL, AU_MODEL_FLOAT_URL } from '../web/src/auRegressor.js';
import { DETECTOR_MODEL_URL } from '../web/src/faceDetector.js';

ort.env.wasm.numThreads = 1;
const bytesOf = (url) => new Uint8Array(readFileSync(fileURLToPath(url)));

test('the shipped models are pre-optimised and open with graph optimisation off', () => {
  for (const url of [AU_MODEL_URL, DETECTOR_MODEL_URL]) {
    const bytes = bytesOf(url);
    assert.ok(isPreoptimized(bytes), `${url.pathname} lacks the ${PREOPTIMIZED_KEY} mark: run models/tools/ort_optimize.py on it`);
    assert.equal(sessionOptions(bytes).graphOptimizationLevel, 'disabled');
  }
});

test('any other model is optimised at load', () => {
  assert.equal(isPreoptimized(bytesOf(AU_MODEL_FLOAT_URL)), false);
  assert.equal(sessionOptions(bytesOf(AU_MODEL_FLOAT_URL)).graphOptimizationLevel, 'all');
  assert.equal(isPreoptimized(new Uint8Array(0)), false);
  assert.equal(isPreoptimized(new TextEncoder().encode(PREOPTIMIZED_KEY.slice(0, -1))), false, 'a cut-off mark is no mark');
  assert.ok(isPreoptimized(new TextEncoder().encode(`xx${PREOPTIMIZED_KEY}`)));
});

test('a pre-optimised model gives the same outputs with optimisation off as on', async () => {
  const cases = [
    [AU_MODEL_URL, 'crop', [1, 3, 96, 96]],
    [DETECTOR_MODEL_URL, 'image', [1, 3, 128, 160]],
  ];
  for (const [url, name, shape] of cases) {
    const bytes = bytesOf(url);
    const off = await createOrtSession(bytes, 'model');
    const on = await ort.InferenceSession.create(bytes, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
    const x = new Float32Array(shape.reduce((a, b) => a * b));
    for (let i = 0, s = 7; i < x.length; i++) x[i] = ((s = (s * 16807) % 2147483647) / 2147483647) * 2 - 1;
    const feeds = { [name]: new ort.Tensor('float32', x, shape) };
    const [a, b] = [await off.run(feeds), await on.run(feeds)];
    for (const k of off.outputNames) {
      const d = a[k].data.reduce((m, v, i) => Math.max(m, Math.abs(v - b[k].data[i])), 0);
      assert.ok(d <= 1e-6, `${url.pathname} ${k}: outputs differ by ${d}`);
    }
    await off.release();
    await on.release();
  }
});

test('a file onnxruntime cannot read is a MODEL error naming what it is', async () => {
  await assert.rejects(createOrtSession(new TextEncoder().encode('hello'), 'the test model'),
    (e) => e.code === 'MODEL' && /the test model cannot be loaded \(.+\)/.test(e.message));
});
