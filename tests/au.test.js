// The AU regressor in onnxruntime-web (Node): same outputs as the training framework on the same
// inputs, sane outputs on real face crops, a clear error on a crop of the wrong size. (Corrupt,
// truncated and missing AU model files, with the tracker's: tracker-input.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, statSync } from 'node:fs';
import { join } from 'node:path';
import { createAuRegressor, AU_INPUT_SIZE, AU_MODEL_FLOAT_URL } from '../web/src/auRegressor.js';
import { AU_NAMES } from '../web/src/auNames.js';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { ROOT, samplePhoto } from './helpers/fixtures.js';

const vectors = JSON.parse(readFileSync(join(ROOT, 'models', 'au24.testvectors.json'), 'utf8'));
const regressor = await createAuRegressor({ threads: 1 });
const floatRegressor = await createAuRegressor({ threads: 1, model: AU_MODEL_FLOAT_URL });

async function runRaw(r, input) {
  r._input.set(input);
  const out = await r._session.run({ [r._inputName]: r._tensor });
  return out[r._outputName].data;
}

// The LCG of models/au/train_au.py test_vectors(), as CHW floats.
function lcgInputs(count, n) {
  let state = 12345;
  const out = [];
  for (let c = 0; c < count; c++) {
    const v = new Float32Array(n);
    for (let i = 0; i < n; i++) {
      state = Number((BigInt(state) * 1103515245n + 12345n) % 2147483648n);
      v[i] = (state >> 16) / 32768;
    }
    out.push(v);
  }
  return out;
}

test('the ONNX models are small; float matches PyTorch, int8 stays close to float', async () => {
  assert.ok(statSync(join(ROOT, 'models', 'au24.onnx')).size <= 5 * 1024 * 1024, 'model <= 5 MB');
  assert.ok(statSync(join(ROOT, 'models', 'au24.int8.onnx')).size <= 1024 * 1024, 'int8 model <= 1 MB');
  assert.equal(regressor.size, AU_INPUT_SIZE);
  const n = 3 * AU_INPUT_SIZE * AU_INPUT_SIZE;
  const inputs = lcgInputs(vectors.outputs.length, n);
  for (let c = 0; c < inputs.length; c++) {
    const y = await runRaw(floatRegressor, inputs[c]);
    assert.equal(y.length, AU_NAMES.length);
    for (let k = 0; k < y.length; k++) assert.ok(Math.abs(y[k] - vectors.outputs[c][k]) < 1e-4, `vector ${c} AU ${AU_NAMES[k]}: ${y[k]} vs ${vectors.outputs[c][k]}`);
  }
  // On a real crop the int8 model agrees with the float one to a few hundredths.
  const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const img = samplePhoto(6);
  assert.ok(tracker.process(img.data, img.width, img.height).face);
  const crop = tracker.crop(AU_INPUT_SIZE);
  const a = Array.from(await floatRegressor.run(crop)), b = Array.from(await regressor.run(crop));
  const maxDiff = Math.max(...a.map((v, k) => Math.abs(v - b[k])));
  assert.ok(maxDiff < 0.06, `int8 vs float max AU difference ${maxDiff}`);
});

test('AUs of a real face crop are finite, in 0..1, and the crop API checks its input', async () => {
  const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const img = samplePhoto(6);
  const f = tracker.process(img.data, img.width, img.height);
  assert.ok(f.face);
  const crop = tracker.crop(AU_INPUT_SIZE);
  assert.equal(crop.length, AU_INPUT_SIZE * AU_INPUT_SIZE * 3);
  const aus = await regressor.run(crop);
  assert.equal(aus.length, 24);
  assert.ok(aus.every((v) => Number.isFinite(v) && v >= 0 && v <= 1));
  // The face the tracker picks in sample6.jpg makes a pout ("duck face"), eyes open.
  const au = (name) => aus[AU_NAMES.indexOf(name)];
  assert.ok(au('mouthPucker') > 0.15, `mouthPucker ${au('mouthPucker')}`);
  assert.ok(au('mouthPucker') > au('mouthSmileLeft') && au('eyeBlinkLeft') < 0.3 && au('jawOpen') < 0.3, Array.from(aus).join(' '));
  await assert.rejects(regressor.run(new Uint8Array(10)), /must be 96x96 RGB/);
  tracker.reset();
  tracker.process(new Uint8Array(64 * 64 * 4), 64, 64);
  assert.equal(tracker.crop(AU_INPUT_SIZE), null, 'no crop without a face');
});
