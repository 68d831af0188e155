// The native build (used by training) and the WASM build (used by the browser) of the same C++
// core must give the same landmarks on the same frames, and describe the same ABI (wasm/src/abi.hpp)
// to their callers: JS (web/src/core.js) and Python (models/au/tracker.py) read the layout from the
// core, and Python's tracker must then see the frame the WASM tracker sees.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, mkdtempSync, readFileSync, writeFileSync, rmSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { coreAbi, loadCore } from '../web/src/core.js';
import { ROOT, SHARED, SKIP_FFMPEG, SKIP_SHARED, samplePhoto, warpFrame } from './helpers/fixtures.js';

const NATIVE = join(ROOT, 'build', 'native', 'native_track');
const NATIVE_SCALAR = join(ROOT, 'build', 'native', 'native_track_scalar');
const LIB = join(ROOT, 'build', 'native', 'libaumotion.so');
const skip = existsSync(NATIVE) ? false : 'needs the native build (bash wasm/build-native.sh, which needs g++)';
const PYTHON = ['python3', 'python'].find((p) => spawnSync(p, ['-c', 'import numpy'], { stdio: 'ignore' }).status === 0);
const skipPython = skip || (existsSync(LIB) ? false : 'needs build/native/libaumotion.so') || (PYTHON ? false : 'needs python3 with numpy');

/** native_track (or its scalar build) over raw RGBA frames: one parsed JSON line per frame. */
function nativeTrack(bin, raw, W, H) {
  const r = spawnSync(bin, [join(ROOT, 'models', 'sdm68.bin'), join(ROOT, 'models', 'face_detector.bin'), String(W), String(H), raw], { encoding: 'utf8', maxBuffer: 1 << 26 });
  assert.equal(r.status, 0, r.stderr);
  return r.stdout.trim().split('\n').map((l) => JSON.parse(l));
}

// Python, through models/au/tracker.py: prints one JSON line.
function python(code, args = []) {
  const r = spawnSync(PYTHON, ['-c', `import sys, json\nsys.path.insert(0, 'models/au')\nimport tracker\n${code}`, ...args], { cwd: ROOT, encoding: 'utf8', maxBuffer: 1 << 24 });
  assert.equal(r.status, 0, r.stderr);
  return JSON.parse(r.stdout);
}

test('JS and Python read the same ABI from the core (native and WASM builds agree)', { skip: skipPython }, async () => {
  const wasm = coreAbi(await loadCore());
  const py = python(`print(json.dumps({
    "abi": tracker.abi(),
    "opts": [tracker.OPT_ACQUIRE, tracker.OPT_KEEP, tracker.OPT_MIN_EYE_DIST, tracker.OPT_DET_MAX_SIDE, tracker.OPT_DET_MIN_NEIGHBORS, tracker.OPT_DET_SCALE],
    "slices": {n: [s.start, s.stop] for n, s in (("confidence", tracker.RES_CONF), ("landmarks", tracker.RES_LM), ("yawPitchRoll", tracker.RES_YPR), ("poseOk", tracker.RES_POSE_OK))},
    "resultSize": tracker.lib().au_result_size()}))`);
  assert.deepEqual(py.abi, JSON.parse(JSON.stringify(wasm)), 'the native core describes the ABI the WASM core does');
  assert.equal(py.resultSize, wasm.resultSize);
  const o = wasm.options;
  assert.deepEqual(py.opts, [o.acquireThreshold, o.keepThreshold, o.minEyeDistance, o.detectorMaxInputSide, o.detectorMinNeighbors, o.detectorScaleFactor]);
  for (const [name, [start, stop]] of Object.entries(py.slices)) {
    assert.deepEqual([start, stop], [wasm.result[name].offset, wasm.result[name].offset + wasm.result[name].length], `tracker.py's ${name}`);
  }
});

test('Python\'s tracker (native) sees the frame the WASM tracker sees, and its errors are the core\'s', { skip: skipPython }, async () => {
  const img = samplePhoto(6);
  const wasm = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const f = wasm.process(img.data, img.width, img.height);
  assert.ok(f.face && f.pose.ok);
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-pyparity-'));
  try {
    const raw = join(dir, 'frame.rgba');
    writeFileSync(raw, img.data);
    const py = python(`import numpy as np
w, h, path = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
t = tracker.Tracker()
t.set_option("detectorMaxInputSide", 960)
r = t.process(np.fromfile(path, np.uint8).reshape(h, w, 4))
errors = []
for call in (lambda: t.fit_box(np.zeros((48, 64, 4), np.uint8), [0, 0, 1e22, 1e22]), lambda: t.set_option(tracker.OPT_DET_SCALE, 5), lambda: t.set_option("frobnicate", 1)):
    try:
        call()
        errors.append(None)
    except (RuntimeError, ValueError) as e:
        errors.append(str(e))
print(json.dumps({"confidence": r.confidence, "landmarks": r.landmarks.ravel().tolist(), "ypr": r.yaw_pitch_roll.tolist(), "poseOk": r.pose_ok, "errors": errors}))`,
    [String(img.width), String(img.height), raw]);
    assert.ok(Math.abs(py.confidence - f.confidence) < 1e-4, `confidence ${py.confidence} vs ${f.confidence}`);
    let maxDiff = 0;
    for (let k = 0; k < 136; k++) maxDiff = Math.max(maxDiff, Math.abs(py.landmarks[k] - f.landmarks[k]));
    assert.ok(maxDiff < 1e-3, `max landmark difference Python (native) vs WASM: ${maxDiff} px`);
    for (let i = 0; i < 3; i++) assert.ok(Math.abs(py.ypr[i] - f.pose.yawPitchRoll[i]) < 0.05, `yaw/pitch/roll ${py.ypr} vs ${f.pose.yawPitchRoll}`);
    assert.equal(py.poseOk, true);
    assert.match(py.errors[0], /^box must be finite, 4 px to 4x the frame in size, and centred near the frame$/);
    assert.match(py.errors[1], /^bad tracker option 5=5(\.0)?: detectorScaleFactor must be over 1 and at most 2$/);
    assert.match(py.errors[2], /^unknown tracker option 'frobnicate'/);
    // The same reasons through the JS API, with codes.
    assert.throws(() => wasm.fitBox(new Uint8Array(64 * 48 * 4), 64, 48, [0, 0, 1e22, 1e22]), (e) => e instanceof AumotionError && e.code === 'BAD_ARGUMENT' && /box must be finite/.test(e.message));
    assert.throws(() => wasm.setOptions({ detectorScaleFactor: 5 }), (e) => e instanceof AumotionError && e.code === 'BAD_OPTION' && /bad value 5 for detectorScaleFactor: detectorScaleFactor must be over 1 and at most 2/.test(e.message));
  } finally {
    rmSync(dir, { recursive: true, force: true });
    wasm.dispose();
  }
});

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
    const native = nativeTrack(NATIVE, raw, W, H);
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

// The core's HOG and regression loops are written so that the compiler vectorises them without
// reordering any float operation (wasm/src/hog.cpp): the vectorised builds (native SSE, WASM
// SIMD) must then track exactly as a build with no vectorisation at all.
test('SIMD and scalar builds track a shared clip the same (within 1e-3 px)', { skip: skip || (existsSync(NATIVE_SCALAR) ? false : 'needs build/native/native_track_scalar (bash wasm/build-native.sh)') || SKIP_SHARED || SKIP_FFMPEG }, async () => {
  const W = 640, H = 480, FRAMES = 60;
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-simd-'));
  try {
    const raw = join(dir, 'clip.rgba');
    const r0 = spawnSync('ffmpeg', ['-v', 'error', '-y', '-i', join(SHARED, 'videos', 'liveportrait_driving--d0.mp4'), '-frames:v', String(FRAMES),
      '-vf', `scale=${W}:${H}:force_original_aspect_ratio=decrease,pad=${W}:${H}:(ow-iw)/2:(oh-ih)/2`, '-pix_fmt', 'rgba', '-f', 'rawvideo', raw]);
    assert.equal(r0.status, 0, String(r0.stderr));
    const scalar = nativeTrack(NATIVE_SCALAR, raw, W, H), simd = nativeTrack(NATIVE, raw, W, H);
    const bytes = readFileSync(raw);
    const wasm = await createFaceTracker();
    assert.equal(scalar.length, FRAMES);
    let native = 0, web = 0, faces = 0;
    scalar.forEach((s, i) => {
      const w = wasm.process(new Uint8Array(bytes.buffer, bytes.byteOffset + i * W * H * 4, W * H * 4), W, H, i);
      assert.equal(simd[i].face, s.face, `frame ${i}: face, native SIMD vs scalar`);
      assert.equal(w.face, s.face === 1, `frame ${i}: face, WASM vs scalar`);
      faces += s.face;
      for (let k = 0; k < 136; k++) {
        native = Math.max(native, Math.abs(simd[i].landmarks[k] - s.landmarks[k]));
        web = Math.max(web, Math.abs(w.landmarks[k] - s.landmarks[k]));
      }
    });
    assert.ok(faces >= FRAMES - 2, `a face on ${faces} of ${FRAMES} frames`);
    assert.ok(native <= 1e-3, `native SIMD vs scalar: ${native} px`);
    assert.ok(web <= 1e-3, `WASM SIMD vs native scalar: ${web} px`);
    wasm.dispose();
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
