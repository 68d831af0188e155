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

// The AU model is trained on crops made natively (models/tools/native.py crop_face) and run on
// crops made in WASM (tracker.crop, four pixels at a time with SIMD): the two must be the same
// bytes, for crop sides that are and are not a multiple of 4 and for a face whose crop runs past
// the frame's edges (border clamping).
test('the face crop is byte-identical in WASM (tracker.crop) and natively (training)', { skip: skipPython }, async () => {
  const img = samplePhoto(6);
  const wasm = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-cropparity-'));
  const compare = (rgba, width, height, what) => {
    const raw = join(dir, 'frame.rgba'), lm = join(dir, 'landmarks.f32');
    writeFileSync(raw, rgba);
    writeFileSync(lm, Buffer.from(Float32Array.from(wasm.frame.landmarks).buffer));
    for (const size of [96, 97, 128]) {
      const web = Buffer.from(wasm.crop(size));
      const py = python(`import numpy as np
sys.path.insert(0, 'models/tools')
import native
w, h, size = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[4])
rgba = np.fromfile(sys.argv[3], np.uint8).reshape(h, w, 4)
crop = native.crop_face(rgba, np.fromfile(sys.argv[5], np.float32).reshape(68, 2), size)
print(json.dumps({"hex": crop.tobytes().hex()}))`, [String(width), String(height), raw, String(size), lm]);
      const nat = Buffer.from(py.hex, 'hex');
      assert.equal(nat.length, size * size * 3);
      let differ = 0;
      for (let i = 0; i < nat.length; i++) differ += nat[i] !== web[i];
      assert.equal(differ, 0, `${what}, ${size} px crop: ${differ} of ${nat.length} bytes differ between WASM and native`);
    }
  };
  try {
    assert.ok(wasm.process(img.data, img.width, img.height).face);
    compare(img.data, img.width, img.height, 'the photo');
    // The face panned left until its jaw leaves the frame: the crop samples beyond x = 0.
    const W = 320, H = 240;
    const at = (cx) => warpFrame(img, { a: 1.6, b: 0, tx: cx - 1.6 * W / 2, ty: 560 - 1.6 * H / 2 }, W, H);
    assert.ok(wasm.process(at(350), W, H).face, 'the face is found in the centred frame');
    for (let cx = 370; cx <= 530; cx += 20) assert.ok(wasm.track(at(cx), W, H).face, `the face is tracked at ${cx}`);
    const lm = wasm.frame.landmarks, eye = Math.hypot(lm[90] - lm[72], lm[91] - lm[73]);
    assert.ok(Math.min(...lm.filter((_, i) => i % 2 === 0)) < 0.3 * eye, 'the face reaches the left edge');
    compare(at(530), W, H, 'a face at the left edge');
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

// While tracking, an RGBA frame is converted to grey only around the last face (wasm/src/capi.cpp,
// FaceTracker::trackInRegion), and the whole frame only when the fit needs more: the landmarks must
// be exactly those of tracking the same frames given as whole grey frames, also when the face jumps
// (the fit leaves the region and falls back), leaves the frame partly, or is lost and found again.
test('tracking converts only the face region to grey and gives exactly the whole-frame landmarks', async () => {
  const img = samplePhoto(6);
  const probe = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const f0 = probe.process(img.data, img.width, img.height);
  assert.ok(f0.face);
  probe.dispose();
  const W = 640, H = 480, s = f0.box[2] / 170;
  const cx = f0.box[0] + f0.box[2] / 2, cy = f0.box[1] + f0.box[3] / 2;
  // The face's centre in the frame per frame: still, drifting right until partly outside, a jump of
  // 0.3 frame widths, a blank frame (lost), back in the middle.
  const centres = [];
  for (let i = 0; i < 8; i++) centres.push([W / 2 + 3 * i, H / 2]);
  for (let i = 0; i < 10; i++) centres.push([W / 2 + 24 + 22 * i, H / 2 + 4 * i]);
  centres.push([W / 2 - 100, H / 2], [W / 2 + 92, H / 2], null, [W / 2, H / 2], [W / 2 + 2, H / 2 - 3]);
  for (const d of [30, 45, 60, 75, 90]) centres.push([W / 2 + d, H / 2 - d / 2], [W / 2, H / 2]);
  const rgba = centres.map((c) => (c ? warpFrame(img, { a: s, b: 0, tx: cx - s * c[0], ty: cy - s * c[1] }, W, H) : new Uint8Array(W * H * 4).fill(128)));
  // The core's grey conversion (wasm/src/image.cpp): BT.601 in 14-bit fixed point.
  const gray = rgba.map((f) => {
    const g = new Uint8Array(W * H);
    for (let i = 0; i < W * H; i++) g[i] = (f[4 * i] * 4899 + f[4 * i + 1] * 9617 + f[4 * i + 2] * 1868 + 8192) >> 14;
    return g;
  });
  const a = await createFaceTracker(), b = await createFaceTracker();
  let tracked = 0;
  try {
    // Margin 0.3 and 0: most fits leave the region and fall back to the whole frame (the default 0.8
    // keeps them inside on these frames).
    for (const [step, margin, label] of [['process', 0.8, 'process'], ['track', 0.8, 'track (then acquire)'], ['process', 0.3, 'process, margin 0.3'], ['track', 0, 'track, margin 0']]) {
      a.setOptions({ trackingRegionMargin: margin });
      b.setOptions({ trackingRegionMargin: margin });
      a.reset();
      b.reset();
      let last = null;
      rgba.forEach((f, i) => {
        let ra = a[step](f, W, H, i), rb = b[step](gray[i], W, H, i);
        if (step === 'track' && !ra.face && !rb.face && centres[i]) {
          // track() never detects: both start from the same box, as the pipeline's detector would
          // start them (the face's box from process() on the first frame, or the last one seen).
          const box = last ?? [centres[i][0] - 85, centres[i][1] - 85, 170, 170];
          ra = a.acquire(null, W, H, [{ box }], i);
          rb = b.acquire(null, W, H, [{ box }], i);
        }
        if (ra.face) last = Array.from(ra.box);
        assert.equal(ra.face, rb.face, `${label}, frame ${i}: face`);
        if (ra.mode === 'tracked') tracked++;
        const la = Array.from(ra.landmarks), lb = Array.from(rb.landmarks);
        assert.deepEqual(la, lb, `${label}, frame ${i}: landmarks (RGBA, region) vs (grey, whole frame)`);
        assert.equal(ra.confidence, rb.confidence, `${label}, frame ${i}: confidence`);
      });
    }
    assert.ok(tracked >= 60, `only ${tracked} tracked frames`);
    assert.throws(() => a.setOptions({ trackingRegionMargin: -1 }), (e) => e instanceof AumotionError && e.code === 'BAD_OPTION' && /trackingRegionMargin must be 0 to 100/.test(e.message));
  } finally {
    a.dispose();
    b.dispose();
  }
});

// The core's vector code never reorders a float operation: the compiler-vectorised loops (grey
// conversion, pyramid, HOG gradients), the hand-written WASM SIMD patch sampler (wasm/src/hog.cpp)
// and the integer SDM regression (wasm/src/int_regression.cpp: WASM SIMD, SSE2 or scalar, exact
// sums). The vectorised builds (native SSE, WASM SIMD) must then track exactly as the scalar build
// (-DAUMOTION_SCALAR, no auto-vectorisation).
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
