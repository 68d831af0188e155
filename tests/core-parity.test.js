// The native build (used by training) and the WASM build (used by the browser) of the same C++
// core must give the same landmarks on the same frames.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, mkdtempSync, writeFileSync, rmSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { ROOT, samplePhoto, warpFrame } from './helpers/fixtures.js';

const NATIVE = join(ROOT, 'build', 'native', 'native_track');
const skip = existsSync(NATIVE) ? false : 'needs the native build (bash wasm/build-native.sh, which needs g++)';

test('native and WASM builds give the same landmarks', { skip }, async () => {
  const img = samplePhoto(6);
  const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const f0 = tracker.process(img.data, img.width, img.height);
  assert.ok(f0.face);
  const W = 640, H = 480, s = f0.box[2] / 170;
  const cx = f0.box[0] + f0.box[2] / 2, cy = f0.box[1] + f0.box[3] / 2;
  const frames = [];
  for (let i = 0; i < 12; i++) {
    const ang = 0.03 * i, sc = s * (1 + 0.02 * i);
    const a = sc * Math.cos(ang), b = sc * Math.sin(ang);
    const fx = W / 2 + 4 * i, fy = H / 2;
    frames.push(warpFrame(img, { a, b, tx: cx - (a * fx - b * fy), ty: cy - (b * fx + a * fy) }, W, H));
  }
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-parity-'));
  try {
    const raw = join(dir, 'frames.rgba');
    writeFileSync(raw, Buffer.concat(frames.map((f) => Buffer.from(f))));
    const r = spawnSync(NATIVE, [join(ROOT, 'models', 'sdm68.bin'), join(ROOT, 'models', 'face_detector.bin'), String(W), String(H), raw], { encoding: 'utf8', maxBuffer: 1 << 26 });
    assert.equal(r.status, 0, r.stderr);
    const native = r.stdout.trim().split('\n').map((l) => JSON.parse(l));
    assert.equal(native.length, frames.length);
    const wasm = await createFaceTracker(); // default options, like native_track
    let maxDiff = 0;
    frames.forEach((f, i) => {
      const res = wasm.process(f, W, H, i);
      assert.equal(res.face, native[i].face === 1, `frame ${i} face flag`);
      for (let k = 0; k < 136; k++) maxDiff = Math.max(maxDiff, Math.abs(res.landmarks[k] - native[i].landmarks[k]));
      assert.ok(Math.abs(res.confidence - native[i].confidence) < 1e-4);
    });
    assert.ok(maxDiff < 1e-3, `max landmark difference native vs WASM: ${maxDiff} px`);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
