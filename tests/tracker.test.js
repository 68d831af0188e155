// The face tracker (WASM core through the JS API) on photos that ship with npm packages and on
// synthetic clips made from them with a known motion; the core's ABI; memory over many frames.
// Always runs: no ../shared needed. Bad input (frames, boxes, options, model files, the C API's
// errors): tracker-input.test.js; losing and finding the face over a sequence, and the real clips:
// tracker-tracking.test.js.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { createFaceTracker, MAX_FRAME_SIDE } from '../web/src/faceTracker.js';
import { coreAbi, loadCore } from '../web/src/core.js';
import { samplePhoto, warpFrame, invertSim, applySim, nme } from './helpers/fixtures.js';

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

// The ABI is defined once (wasm/src/abi.hpp) and reported by the core (au_abi_json): the tracker
// reads its offsets, option keys and modes from there. The description must be the layout the core
// really writes, so it is checked against a real frame, field by field.
test('the core reports its ABI, and it is the layout the core writes and the tracker reads', async () => {
  const core = await loadCore();
  const abi = coreAbi(core);
  assert.equal(coreAbi(core), abi, 'read once per core');
  assert.ok(Object.isFrozen(abi) && Object.isFrozen(abi.result.landmarks));
  assert.equal(abi.resultSize, core._au_result_size());
  assert.equal(abi.maxFrameSide, MAX_FRAME_SIDE);
  // The smallest box the core fits from, which the face detector reads too (it drops smaller detections
  // before NMS): the core applies it, in fitBox and acquire alike.
  assert.ok(Number.isInteger(abi.minBoxSide) && abi.minBoxSide >= 1);
  {
    const t = await createFaceTracker(), s = abi.minBoxSide, px = new Uint8Array(64 * 64 * 4);
    assert.doesNotThrow(() => t.fitBox(px, 64, 64, [20, 20, s, s]));
    assert.doesNotThrow(() => t.acquire(px, 64, 64, [{ box: [20, 20, s, s] }]));
    assert.throws(() => t.fitBox(px, 64, 64, [20, 20, s - 0.01, s]), (e) => e.code === 'BAD_ARGUMENT' && /box must be finite, 4 px/.test(e.message));
    assert.throws(() => t.acquire(px, 64, 64, [{ box: [20, 20, s, s] }, { box: [20, 20, s, s - 0.01] }]), (e) => e.code === 'BAD_ARGUMENT' && /box 1 must be finite, 4 px/.test(e.message));
    t.dispose();
  }
  assert.deepEqual(abi.modes, ['none', 'detected', 'tracked']);
  assert.deepEqual(Object.keys(abi.options), ['acquireThreshold', 'keepThreshold', 'minEyeDistance', 'detectorMaxInputSide', 'detectorMinNeighbors', 'detectorScaleFactor', 'trackingRegionMargin']);
  for (const [layout, size] of [[abi.result, abi.resultSize], [abi.pose, abi.poseSize]]) {
    let next = 0;
    for (const [name, { offset, length }] of Object.entries(layout)) {
      assert.equal(offset, next, `${name} follows the previous field`);
      assert.ok(length >= 1);
      next = offset + length;
    }
    assert.equal(next, size, 'the fields fill the array');
  }
  assert.equal(abi.result.landmarks.length, 136);
  assert.equal(Object.values(abi.status).filter((rc) => rc < 0).length, 4);
  // A real frame: the raw floats at the reported offsets are what each field means.
  const img = samplePhoto(6);
  tracker.reset();
  const f = tracker.process(img.data, img.width, img.height, 0);
  assert.ok(f.face && f.pose.ok);
  const raw = core.HEAPF32.slice(core._au_tracker_result(tracker._h) >> 2, (core._au_tracker_result(tracker._h) >> 2) + abi.resultSize);
  const field = (name) => raw.subarray(abi.result[name].offset, abi.result[name].offset + abi.result[name].length);
  assert.equal(field('face')[0], 1);
  assert.equal(abi.modes[field('mode')[0]], f.mode);
  assert.equal(field('confidence')[0], f.confidence);
  assert.ok(f.confidence > 0.5 && f.confidence <= 1);
  const lm = field('landmarks'), box = field('box');
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (let i = 0; i < 68; i++) { x0 = Math.min(x0, lm[2 * i]); x1 = Math.max(x1, lm[2 * i]); y0 = Math.min(y0, lm[2 * i + 1]); y1 = Math.max(y1, lm[2 * i + 1]); }
  assert.ok(Math.abs(box[0] - x0) < 1e-3 && Math.abs(box[1] - y0) < 1e-3 && Math.abs(box[2] - (x1 - x0)) < 1e-3 && Math.abs(box[3] - (y1 - y0)) < 1e-3, 'the box is the landmarks\' bounding box');
  const q = field('quaternion');
  assert.ok(Math.abs(Math.hypot(...q) - 1) < 1e-4, `unit quaternion ${q}`);
  assert.ok(field('translation')[2] < 0, 'the face is in front of the camera (z < 0)');
  assert.ok(field('reprojectionError')[0] > 0 && field('reprojectionError')[0] < 20);
  assert.equal(field('poseOk')[0], 1);
  assert.deepEqual(f.box, box);
  assert.deepEqual(f.landmarks, lm);
  assert.deepEqual(f.pose.quaternion, q);
  assert.deepEqual(f.pose.yawPitchRoll, field('yawPitchRoll'));
  assert.deepEqual(f.pose.translation, field('translation'));
  assert.equal(f.pose.reprojectionError, field('reprojectionError')[0]);
  // solveHeadPose reads au_solve_pose's output through the pose layout: the same pose from the same landmarks.
  const { solveHeadPose } = await import('../web/src/faceTracker.js');
  const pose = await solveHeadPose(f.landmarks, img.width, img.height);
  for (let i = 0; i < 3; i++) assert.ok(Math.abs(pose.yawPitchRoll[i] - f.pose.yawPitchRoll[i]) < 1e-3, `yaw/pitch/roll ${pose.yawPitchRoll} vs ${f.pose.yawPitchRoll}`);
  assert.ok(Math.abs(Math.hypot(...pose.quaternion) - 1) < 1e-4 && pose.translation[2] < 0 && pose.reprojectionError > 0);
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
