// The face tracker (WASM core through the JS API) on photos that ship with npm packages and on
// synthetic clips made from them with a known motion. Always runs: no ../shared needed.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { ROOT, samplePhoto, warpFrame, invertSim, applySim, nme } from './helpers/fixtures.js';

const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });

function eyeDistance(lm) {
  return Math.hypot(lm[90] - lm[72], lm[91] - lm[73]);
}

test('finds and fits a face in real group photos', () => {
  let found = 0;
  for (let n = 1; n <= 6; n++) {
    const img = samplePhoto(n);
    tracker.reset();
    const f = tracker.process(img.data, img.width, img.height, 0);
    if (!f.face) continue;
    found++;
    assert.ok(f.confidence > 0.5 && f.confidence <= 1, `confidence ${f.confidence}`);
    const [x, y, w, h] = f.box;
    assert.ok(w > 40 && h > 40 && x >= 0 && y >= 0 && x + w <= img.width && y + h <= img.height, `box ${f.box}`);
    // Anatomy: eyes above the nose tip above the mouth, left/right not swapped.
    const lm = f.landmarks;
    assert.ok(lm[2 * 36] < lm[2 * 45], 'right eye corner (36) is left of the left one (45) in the image');
    assert.ok(lm[2 * 30 + 1] > lm[2 * 27 + 1] && lm[2 * 57 + 1] > lm[2 * 30 + 1], 'nose bridge < nose tip < lower lip (y)');
    assert.ok(f.pose.ok && Math.abs(f.pose.yawPitchRoll[0]) < 60, `pose ${f.pose.yawPitchRoll}`);
  }
  assert.ok(found >= 4, `a face in ${found} of 6 photos`);
});

// A clip rendered from a photo: the camera pans, zooms and rolls around one face, so the true
// landmarks of every frame follow from frame 0's through the known similarity transforms.
function syntheticClip(img, face, count) {
  const cx = face[0] + face[2] / 2, cy = face[1] + face[3] / 2;
  const W = 640, H = 480;
  const sims = [];
  for (let i = 0; i < count; i++) {
    const t = i / (count - 1);
    const zoom = 1 + 0.25 * Math.sin(2 * Math.PI * t);           // face size changes by +-25 %
    const angle = (18 * Math.PI / 180) * Math.sin(4 * Math.PI * t); // in-plane roll +-18 degrees
    const s = (face[2] / 180) / zoom;                              // source px per frame px
    const a = s * Math.cos(angle), b = s * Math.sin(angle);
    const px = 120 * Math.sin(2 * Math.PI * t), py = 50 * Math.cos(2 * Math.PI * t); // pan
    // Frame centre (W/2 + px, H/2 + py) shows the face centre.
    const fx = W / 2 + px, fy = H / 2 + py;
    sims.push({ a, b, tx: cx - (a * fx - b * fy), ty: cy - (b * fx + a * fy) });
  }
  return { W, H, sims };
}

test('tracks a synthetic clip with known pan, zoom and in-plane rotation', () => {
  const img = samplePhoto(6);
  tracker.reset();
  const first = tracker.process(img.data, img.width, img.height, 0);
  assert.ok(first.face, 'a face in sample6.jpg');
  const face = Array.from(first.box);
  const srcLandmarks = Array.from(first.landmarks); // reference in source pixels
  const { W, H, sims } = syntheticClip(img, face, 48);
  const buf = new Uint8Array(W * H * 4);
  tracker.reset();
  const errors = [];
  let tracked = 0;
  sims.forEach((sim, i) => {
    warpFrame(img, sim, W, H, buf);
    const f = tracker.process(buf, W, H, i * 33.3);
    assert.ok(f.face, `face lost at frame ${i}`);
    if (f.mode === 'tracked') tracked++;
    const inv = invertSim(sim);
    const expected = [];
    for (let k = 0; k < 68; k++) expected.push(...applySim(inv, srcLandmarks[2 * k], srcLandmarks[2 * k + 1]));
    errors.push(nme(f.landmarks, expected));
    // The in-plane roll of the shape follows the camera roll (sign: image y points down).
    const lm = f.landmarks;
    const roll = Math.atan2(lm[91] - lm[73], lm[90] - lm[72]);
    const rollTrue = Math.atan2(expected[91] - expected[73], expected[90] - expected[72]);
    assert.ok(Math.abs(roll - rollTrue) < 0.08, `frame ${i}: roll ${roll} vs ${rollTrue}`);
  });
  const mean = errors.reduce((s, e) => s + e, 0) / errors.length;
  assert.ok(mean < 0.04, `mean landmark deviation from the known motion ${mean.toFixed(4)} of the eye distance`);
  assert.ok(tracked >= sims.length - 3, `tracked (not re-detected) in ${tracked}/${sims.length} frames`);
});

test('reports no face on a blank frame and on noise', () => {
  tracker.reset();
  const W = 320, H = 240;
  const blank = new Uint8Array(W * H * 4).fill(128);
  assert.equal(tracker.process(blank, W, H, 0).face, false);
  const noise = new Uint8Array(W * H * 4);
  let seed = 7;
  for (let i = 0; i < noise.length; i++) noise[i] = (seed = (seed * 1103515245 + 12345) >>> 0) >>> 24;
  assert.equal(tracker.process(noise, W, H, 1).face, false);
});

test('rejects frames of the wrong size with a clear error, and stays usable', () => {
  assert.throws(() => tracker.process(new Uint8Array(10), 4, 4), /neither RGBA nor gray/);
  assert.throws(() => tracker.process(new Uint8Array(4), 0, 1), /frame size/);
  assert.throws(() => tracker.process(new Uint8Array(4), 9000, 1), /frame size/);
  assert.throws(() => tracker.process('pixels', 1, 1), /must be a Uint8Array/);
  const frame = new Uint8Array(64 * 64);
  assert.throws(() => tracker.fitBox(frame, 64, 64, [0, 0, 1e22, 1e22]), /box must be finite, 4 px to 4x the frame/);
  assert.throws(() => tracker.fitBox(frame, 64, 64, [NaN, 0, 20, 20]), /box must be/);
  assert.throws(() => tracker.fitBox(frame, 64, 64, [5000, 5000, 20, 20]), /centred near the frame/);
  const one = tracker.process(new Uint8Array(4), 1, 1);
  assert.equal(one.face, false);
  const img = samplePhoto(6);
  tracker.reset();
  assert.ok(tracker.process(img.data, img.width, img.height).face, 'still tracks after bad calls');
});

test('a truncated or corrupt model is a clear error, not a crash', async () => {
  const good = readFileSync(join(ROOT, 'models', 'sdm68.bin'));
  const cases = [
    [new Uint8Array(0), /empty|truncated|size/],
    [good.subarray(0, 1000), /checksum|truncated/],
    [Uint8Array.from(good, (v, i) => (i === 5000 ? v ^ 0xff : v)), /checksum/],
    [new TextEncoder().encode('not a model at all, just text'), /magic/],
  ];
  for (const [bytes, pattern] of cases) {
    await assert.rejects(createFaceTracker({ sdmModel: bytes }), (err) => pattern.test(err.message), String(pattern));
  }
  const det = readFileSync(join(ROOT, 'models', 'face_detector.bin'));
  await assert.rejects(createFaceTracker({ faceDetector: det.subarray(0, det.length - 7) }), /face detector|checksum|truncated|size/i);
});

test('memory stays flat over many frames (no per-frame allocation)', async () => {
  const { loadCore } = await import('../web/src/core.js');
  const core = await loadCore();
  const img = samplePhoto(6);
  tracker.reset();
  const f0 = tracker.process(img.data, img.width, img.height);
  const W = 320, H = 240, s = f0.box[2] / 90;
  const cx = f0.box[0] + f0.box[2] / 2, cy = f0.box[1] + f0.box[3] / 2;
  const frames = [0, 1, 2, 3, 4, 5, 6, 7].map((i) => warpFrame(img, { a: s, b: 0, tx: cx - s * (W / 2 + 3 * i), ty: cy - s * H / 2 }, W, H));
  tracker.reset();
  for (let i = 0; i < 50; i++) tracker.process(frames[i % 8], W, H, i);
  const wasmBefore = core.HEAPU8.length;
  global.gc?.();
  const heapBefore = process.memoryUsage().heapUsed;
  let tracked = 0;
  for (let i = 0; i < 1500; i++) if (tracker.process(frames[pingPong(i)], W, H, i).mode === "tracked") tracked++;
  global.gc?.();
  assert.ok(tracked > 1400, `tracked ${tracked} of 1500`);
  assert.equal(core.HEAPU8.length, wasmBefore, 'WASM memory did not grow');
  const grown = process.memoryUsage().heapUsed - heapBefore;
  assert.ok(grown < 8 * 1024 * 1024, `JS heap grew by ${grown} bytes over 1500 frames`);
});

// 0,1,...,7,6,...,1,0,1,...: the face moves 3 px a frame, never jumps.
function pingPong(i) {
  const k = i % 14;
  return k < 8 ? k : 14 - k;
}
