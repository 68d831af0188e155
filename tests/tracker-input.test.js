// Bad input to the face tracker and the stages around it (createAumotion, solveHeadPose, the AU
// regressor): each is a clear, specific AumotionError (a code, and a message naming the problem),
// never a crash, and leaves everything usable: a good call afterwards works.
//   Model files: corrupt, truncated, text and missing SDM, face-detector and AU models, through
//   createFaceTracker, createAumotion and createAuRegressor; a failed createAumotion frees the half
//   it loaded.
//   Frames: 1x1 and 4K frames work (a real face in a 3840x2160 frame is found); wrong buffer sizes,
//   types and frame sizes are errors. Boxes (fitBox), landmarks (solveHeadPose), tracker options,
//   intrinsics and AU crops that are NaN, infinite, out of range or the wrong size are errors; so is
//   any call on a disposed tracker.
//   The core's C API: every failing call leaves its own reason in au_tracker_error.
// Always runs: no ../shared and no tools needed. (The tracker on good frames: tracker.test.js; over
// a sequence, losing and finding the face: tracker-tracking.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { ROOT, samplePhoto, warpFrame } from './helpers/fixtures.js';
import { createFaceTracker, solveHeadPose } from '../web/src/faceTracker.js';
import { createAumotion } from '../web/src/pipeline.js';
import { createAuRegressor } from '../web/src/auRegressor.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { coreAbi, loadCore, readCString } from '../web/src/core.js';

const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
const text = (s) => new TextEncoder().encode(s);
const models = (name) => new Uint8Array(readFileSync(join(ROOT, 'models', name)));

/** An assert.throws/rejects validator: an AumotionError with `code` whose message matches `pattern`. */
const coded = (code, pattern) => (e) => e instanceof AumotionError && e.code === code && pattern.test(e.message);

// ---- model files --------------------------------------------------------------------------------

test('API: corrupt or truncated model bytes are clear errors (SDM, face detector, AU model); a good pipeline still loads after', async () => {
  const sdm = models('sdm68.bin'), det = models('face_detector.bin'), au = models('au24.int8.onnx');
  const flip = (b, at) => Uint8Array.from(b, (v, i) => (i === at ? v ^ 0xff : v));
  const trackerCases = [
    ['sdmModel', new Uint8Array(0), /SDM model: the file is empty/],
    ['sdmModel', sdm.subarray(0, sdm.length >> 1), /SDM.*(truncated|checksum)/i],
    ['sdmModel', flip(sdm, 4000), /checksum/],
    ['sdmModel', text('not a model, just text'), /magic|not an aumotion/i],
    ['faceDetector', new Uint8Array(0), /face detector: the file is empty/],
    ['faceDetector', det.subarray(0, det.length - 7), /face detector.*(truncated|checksum|size)/i],
    ['faceDetector', text('hello'), /face detector.*truncated/i],
    ['faceDetector', flip(det, 3000), /face detector.*checksum|checksum/i],
    ['sdmModel', sdm.subarray(0, 1000), /SDM.*(truncated|checksum)/i],
  ];
  for (const [option, bytes, pattern] of trackerCases) {
    await assert.rejects(createFaceTracker({ [option]: bytes }), (e) => {
      assert.ok(e instanceof AumotionError && e.code === 'MODEL', `${option}: ${e.code} ${e.message}`);
      assert.match(e.message, pattern, `${option}: ${e.message}`);
      return true;
    });
    await assert.rejects(createAumotion({ tracker: { [option]: bytes }, au: false }), coded('MODEL', pattern));
  }
  for (const bytes of [new Uint8Array(0), au.subarray(0, au.length * 0.3), text('not an onnx model')]) {
    await assert.rejects(createAuRegressor({ model: bytes, threads: 1 }), /the AU model cannot be loaded \(.+\)/);
  }
  await assert.rejects(createFaceTracker({ sdmModel: join(ROOT, 'no', 'such', 'sdm.bin') }), coded('FETCH', /^cannot read the SDM landmark model at .*sdm\.bin: ENOENT$/));
  await assert.rejects(createAuRegressor({ model: join(ROOT, 'no', 'such.onnx') }), /cannot read the AU model at .*such\.onnx: ENOENT/);
  // Usable afterwards: the default models load and find the face.
  const pipeline = await createAumotion({ au: { threads: 1 } });
  const img = samplePhoto(6);
  const f = await pipeline.process(img.data, img.width, img.height, 0);
  assert.ok(f.face && f.aus?.length === 24, 'the pipeline works after the failed loads');
  await pipeline.dispose();
});

test('API: a .wasm that is not this build\'s core is MODEL, naming the mismatch, before anything runs; the package\'s core still loads', async () => {
  const header = [0x00, 0x61, 0x73, 0x6d, 0x01, 0x00, 0x00, 0x00];
  const str = (s) => [s.length, ...text(s)];
  // One function type () -> (), imported as env.nope: another build's .wasm imports what its own .js provides.
  const importsMore = Uint8Array.from([...header, 0x01, 0x04, 0x01, 0x60, 0x00, 0x00, 0x02, 0x0c, 0x01, ...str('env'), ...str('nope'), 0x00, 0x00]);
  // A memory and nothing else: no function the .js calls.
  const onlyMemory = Uint8Array.from([...header, 0x05, 0x03, 0x01, 0x00, 0x01, 0x07, 0x0a, 0x01, ...str('memory'), 0x02, 0x00]);
  const cases = [
    [text('not wasm'), /not a build of this aumotion_core\.js: not WebAssembly \(/],
    [Uint8Array.from(header), /not a build of this aumotion_core\.js: it has no export memory/],
    [importsMore, /not a build of this aumotion_core\.js: it imports env\.nope, which this \.js does not provide/],
    [onlyMemory, /not a build of this aumotion_core\.js: it has no export \w+/],
  ];
  for (const [wasm, pattern] of cases) {
    await assert.rejects(createFaceTracker({ wasm }), coded('MODEL', pattern), String(pattern));
  }
  await assert.rejects(createAumotion({ tracker: { wasm: importsMore }, au: false }), coded('MODEL', /imports env\.nope/));
  const wasm = new Uint8Array(readFileSync(join(ROOT, 'wasm', 'dist', 'aumotion_core.wasm')));
  const own = await createFaceTracker({ wasm });
  const img = samplePhoto(6);
  assert.ok(own.process(img.data, img.width, img.height).face, 'a tracker on a core instantiated from the package\'s own .wasm finds the face');
  own.dispose();
  const pipeline = await createAumotion({ tracker: { wasm }, au: false }); // tracker and detector on that core
  assert.ok((await pipeline.process(img.data, img.width, img.height, 0)).face, 'a pipeline on it finds the face');
  await pipeline.dispose();
});

test('a truncated or corrupt model is a clear error, not a crash', async () => {
  const good = readFileSync(join(ROOT, 'models', 'sdm68.bin'));
  // Checked above, more strictly, and so not repeated here: the empty SDM model, the face detector
  // without its last 7 bytes, the SDM model at a path that does not exist.
  const cases = [
    [good.subarray(0, 1000), /checksum|truncated/],
    [Uint8Array.from(good, (v, i) => (i === 5000 ? v ^ 0xff : v)), /checksum/],
    [new TextEncoder().encode('not a model at all, just text'), /magic/],
  ];
  for (const [bytes, pattern] of cases) {
    await assert.rejects(createFaceTracker({ sdmModel: bytes }), coded('MODEL', pattern), String(pattern));
  }
});

test('a corrupt AU model is a clear error', async () => {
  const bytes = readFileSync(join(ROOT, 'models', 'au24.onnx'));
  await assert.rejects(createAuRegressor({ model: bytes.subarray(0, 2000) }), /AU model cannot be loaded/);
  await assert.rejects(createAuRegressor({ model: new TextEncoder().encode('hello') }), /AU model cannot be loaded/);
});

// createAumotion loads the tracker and the AU model in parallel; when one fails, the other must be
// disposed, or every retry with a bad AU model leaks a tracker (its WASM memory, ~7-10 MB).
test('API: a failed createAumotion leaves no tracker behind (WASM memory flat over repeated failures)', async () => {
  const core = await loadCore();
  const bad = text('not an onnx model');
  const settle = () => new Promise((r) => setTimeout(r, 200));
  for (let i = 0; i < 2; i++) { await createAumotion({ au: { model: bad, threads: 1 } }).catch(() => {}); await settle(); }
  const before = core.HEAPU8.length;
  for (let i = 0; i < 8; i++) { await createAumotion({ au: { model: bad, threads: 1 } }).catch(() => {}); await settle(); }
  assert.equal(core.HEAPU8.length, before, `WASM memory ${before / 2 ** 20} -> ${core.HEAPU8.length / 2 ** 20} MB over 8 failed loads`);
});

// ---- frames, boxes, landmarks, options --------------------------------------------------------

test('API: 1x1 and 4K frames work (a face scaled into 3840x2160 is found); wrong sizes, empty images, NaN/inf boxes and landmarks are clear errors', async () => {
  const pipeline = await createAumotion({ au: { threads: 1 } });
  const { tracker } = pipeline;
  try {
    // 1x1, RGBA and gray: no face, no error.
    assert.equal((await pipeline.process(new Uint8Array(4).fill(200), 1, 1, 0)).face, false);
    assert.equal((await pipeline.process(new Uint8Array(1), 1, 1, 0)).face, false);
    // 4K: the sample photo's face scaled to ~600 px wide, centred at (60 %, 40 %) of the frame.
    const img = samplePhoto(6);
    const f0 = await pipeline.process(img.data, img.width, img.height, 0);
    assert.ok(f0.face);
    const box = Array.from(f0.box);
    const W = 3840, H = 2160, s = box[2] / 600, cx = box[0] + box[2] / 2, cy = box[1] + box[3] / 2;
    // That face alone (the group photo's other faces greyed out), so "the face" is this one whichever
    // face a detector ranks first.
    const alone = { ...img, data: Uint8Array.from(img.data) };
    for (let yy = 0; yy < img.height; yy++) {
      for (let xx = 0; xx < img.width; xx++) {
        if (Math.abs(xx - cx) > box[2] || Math.abs(yy - cy) > box[3]) alone.data.fill(128, 4 * (yy * img.width + xx), 4 * (yy * img.width + xx) + 3);
      }
    }
    const frame = warpFrame(alone, { a: s, b: 0, tx: cx - s * W * 0.6, ty: cy - s * H * 0.4 }, W, H);
    pipeline.reset();
    const t0 = performance.now();
    const f = await pipeline.process(frame, W, H, 0);
    const ms = performance.now() - t0;
    assert.ok(f.face, 'a face in the 4K frame');
    const [x, y, w, h] = f.box;
    assert.ok(Math.abs(x + w / 2 - W * 0.6) < w / 3 && Math.abs(y + h / 2 - H * 0.4) < h / 3, `4K box ${Array.from(f.box).map(Math.round)} around (${W * 0.6}, ${H * 0.4})`);
    assert.ok(w > 400 && w < 800, `4K face width ${w}`);
    assert.equal(f.aus?.length, 24, 'AUs on the 4K frame');
    console.log(`# 4K frame (3840x2160, face ~600 px): ${ms.toFixed(0)} ms`);
    // Also as gray bytes.
    const gray = new Uint8Array(W * H);
    for (let i = 0; i < gray.length; i++) gray[i] = frame[4 * i + 1];
    pipeline.reset();
    assert.ok((await pipeline.process(gray, W, H, 0)).face, 'a face in the 4K gray frame');

    // Wrong buffer sizes, empty images, bad sizes: BAD_ARGUMENT errors naming the problem.
    assert.throws(() => tracker.process(new Uint8Array(0), 0, 0), coded('BAD_ARGUMENT', /^frame size 0x0 is not between 1x1 and 8192x8192$/));
    assert.throws(() => tracker.process(new Uint8Array(0), 10, 10), coded('BAD_ARGUMENT', /^0 bytes is neither RGBA nor gray for 10x10$/));
    assert.throws(() => tracker.process(new Uint8Array(W * H * 4 - 1), W, H), coded('BAD_ARGUMENT', /neither RGBA nor gray for 3840x2160/));
    assert.throws(() => tracker.process(new Uint8Array(12), 2, 2), coded('BAD_ARGUMENT', /neither RGBA nor gray/));
    assert.throws(() => tracker.process(new Uint8Array(16), NaN, 2), coded('BAD_ARGUMENT', /frame size NaN/));
    assert.throws(() => tracker.process(new Uint8Array(16), 2.5, 2), coded('BAD_ARGUMENT', /frame size/));
    assert.throws(() => tracker.process(new Float32Array(16), 2, 2), coded('BAD_ARGUMENT', /must be a Uint8Array/));
    assert.throws(() => tracker.process(null, 2, 2), coded('BAD_ARGUMENT', /^no 2x2 frame is loaded \(pass its pixels\)$/)); // null = the frame already loaded
    await assert.rejects(pipeline.process(new Uint8Array(3), 1, 1, 0), coded('BAD_ARGUMENT', /neither RGBA nor gray/));
    // fitBox: NaN/inf/huge/off-frame/missing boxes.
    const px = new Uint8Array(64 * 64 * 4);
    for (const b of [[NaN, 0, 20, 20], [0, 0, Infinity, 20], [0, 0, 20, -Infinity], [0, 0, 1e22, 1e22], [5000, 5000, 20, 20], [0, 0, 2, 2]]) {
      assert.throws(() => tracker.fitBox(px, 64, 64, b), coded('BAD_ARGUMENT', /^fitBox failed \(-1\): box must be finite/), String(b));
    }
    assert.throws(() => tracker.fitBox(px, 64, 64, null), coded('BAD_ARGUMENT', /fitBox needs a box \[x, y, w, h\]/));
    assert.throws(() => tracker.fitBox(px, 64, 64, [1, 2]), coded('BAD_ARGUMENT', /fitBox needs a box/));
    assert.throws(() => tracker.fitBox(new Uint8Array(0), 0, 0, [0, 0, 10, 10]), coded('BAD_ARGUMENT', /frame size 0x0/));
    // Landmarks for the pose solver: NaN/inf -> no pose (null), wrong length -> BAD_ARGUMENT.
    for (const v of [NaN, Infinity, -Infinity]) {
      const lm = Float32Array.from(f0.landmarks);
      lm[60] = v;
      assert.equal(await solveHeadPose(lm, img.width, img.height), null, `a landmark = ${v}`);
      assert.equal(await solveHeadPose(new Float32Array(136).fill(v), img.width, img.height), null);
    }
    assert.equal(await solveHeadPose(new Float32Array(136), img.width, img.height), null, 'all landmarks at one point');
    await assert.rejects(solveHeadPose(new Float32Array(10), 640, 480), coded('BAD_ARGUMENT', /needs 68 landmarks \(136 numbers/));
    await assert.rejects(solveHeadPose(null, 640, 480), coded('BAD_ARGUMENT', /needs 68 landmarks/));
    assert.equal(await solveHeadPose(f0.landmarks, 0, 480), null, 'a 0-wide image');
    const pose = await solveHeadPose(Float32Array.from([...f0.landmarks, 1, 2, 3]), img.width, img.height);
    assert.ok(pose?.ok, 'extra values after the 136 are ignored');
    // Tracker options: NaN/inf/unknown.
    assert.throws(() => tracker.setOptions({ acquireThreshold: NaN }), coded('BAD_OPTION', /bad value NaN for acquireThreshold: tracker option values must be finite numbers/));
    assert.throws(() => tracker.setOptions({ detectorScaleFactor: Infinity }), coded('BAD_OPTION', /bad value Infinity/));
    assert.throws(() => tracker.setOptions({ frobnicate: 1 }), coded('BAD_OPTION', /unknown tracker option "frobnicate"/));
    // The AU regressor: a crop of the wrong size.
    await assert.rejects(pipeline.regressor.run(new Uint8Array(10)), /the AU crop must be \d+x\d+ RGB/);
    await assert.rejects(pipeline.regressor.run(null), /the AU crop must be/);
    // Still usable after all of it.
    pipeline.reset();
    const again = await pipeline.process(img.data, img.width, img.height, 0);
    assert.ok(again.face && again.aus.length === 24, 'tracks after the bad calls');
  } finally {
    await pipeline.dispose();
  }
});

test('rejects frames of the wrong size with a clear error, and stays usable', () => {
  assert.throws(() => tracker.process(new Uint8Array(10), 4, 4), coded('BAD_ARGUMENT', /neither RGBA nor gray/));
  assert.throws(() => tracker.process(new Uint8Array(4), 0, 1), coded('BAD_ARGUMENT', /frame size/));
  assert.throws(() => tracker.process(new Uint8Array(4), 9000, 1), coded('BAD_ARGUMENT', /frame size 9000x1 is not between 1x1 and 8192x8192/));
  assert.throws(() => tracker.process('pixels', 1, 1), coded('BAD_ARGUMENT', /must be a Uint8Array/));
  const frame = new Uint8Array(64 * 64);
  assert.throws(() => tracker.fitBox(frame, 64, 64, [0, 0, 1e22, 1e22]), coded('BAD_ARGUMENT', /box must be finite, 4 px to 4x the frame/));
  assert.throws(() => tracker.fitBox(frame, 64, 64, [NaN, 0, 20, 20]), coded('BAD_ARGUMENT', /box must be/));
  assert.throws(() => tracker.fitBox(frame, 64, 64, [5000, 5000, 20, 20]), coded('BAD_ARGUMENT', /centred near the frame/));
  assert.throws(() => tracker.fitBox(frame, 64, 64, [1, 2]), coded('BAD_ARGUMENT', /fitBox needs a box/));
  // (An unknown option "frobnicate": checked above, with the same call.)
  assert.throws(() => tracker.setOptions({ toString: 1 }), coded('BAD_OPTION', /unknown tracker option "toString"/));
  assert.throws(() => tracker.setOptions({ detectorMinNeighbors: 99 }), coded('BAD_OPTION', /bad value 99 for detectorMinNeighbors: detectorMinNeighbors must be 0 to 50/));
  assert.throws(() => tracker.setIntrinsics({ fx: 0, fy: 500, cx: 320, cy: 240 }), coded('BAD_ARGUMENT', /bad intrinsics fx=0 .*: intrinsics need finite fx > 0/));
  assert.throws(() => tracker.setIntrinsics({ fx: 500, fy: 500, cx: NaN, cy: 240 }), coded('BAD_ARGUMENT', /bad intrinsics/));
  const one = tracker.process(new Uint8Array(4), 1, 1);
  assert.equal(one.face, false);
  const img = samplePhoto(6);
  tracker.reset();
  assert.ok(tracker.process(img.data, img.width, img.height).face, 'still tracks after bad calls');
});

test('a disposed tracker says so (DISPOSED), and dispose twice is harmless', async () => {
  const t = await createFaceTracker();
  t.dispose();
  t.dispose();
  assert.throws(() => t.process(new Uint8Array(4), 1, 1), coded('DISPOSED', /the tracker was disposed/));
  assert.throws(() => t.fitBox(new Uint8Array(4), 1, 1, [0, 0, 4, 4]), coded('DISPOSED', /the tracker was disposed/));
  assert.throws(() => t.setOptions({ keepThreshold: 0.5 }), coded('DISPOSED', /the tracker was disposed/));
  assert.equal(t.crop(64), null);
});

// ---- the C API ---------------------------------------------------------------------------------

// Every failing call of the C API leaves a specific reason in au_tracker_error, never a stale or
// empty one: each case below fails differently from the one before it.
test('every failure of the C API sets a specific error message (fit_box included)', async () => {
  const core = await loadCore();
  const { status } = coreAbi(core);
  const error = (h) => readCString(core, core._au_tracker_error(h));
  const h = tracker._h;
  const W = 64, H = 48;
  assert.ok(core._au_tracker_frame_buffer(h, W, H, 4));
  const expectFail = (what, rc, code, pattern) => {
    assert.equal(rc, code, `${what}: return code`);
    const message = error(h);
    assert.match(message, pattern, `${what}: "${message}"`);
    core._au_tracker_set_option(h, 9999, 0); // a different failure in between, so a stale message shows
    assert.match(error(h), /unknown tracker option key 9999/);
  };
  // fit_box: each failure path, bad box, bad channels, a frame bigger than the buffer, bad sizes.
  expectFail('fit_box, huge box', core._au_tracker_fit_box(h, W, H, 4, 0, 0, 1e22, 1e22, 1), status.args, /^box must be finite, 4 px to 4x the frame in size, and centred near the frame$/);
  expectFail('fit_box, channels', core._au_tracker_fit_box(h, W, H, 3, 0, 0, 20, 20, 1), status.size, /^channels must be 1 \(gray\) or 4 \(RGBA\), not 3$/);
  expectFail('fit_box, frame > buffer', core._au_tracker_fit_box(h, 4096, 4096, 4, 0, 0, 20, 20, 1), status.size, /^a 4096x4096 frame of 4 channels needs 67108864 bytes, but the frame buffer holds \d+/);
  expectFail('fit_box, 0x0', core._au_tracker_fit_box(h, 0, 0, 4, 0, 0, 20, 20, 1), status.size, /^frame size 0x0 is not between 1x1 and 8192x8192$/);
  expectFail('fit_box, 9000 wide', core._au_tracker_fit_box(h, 9000, 10, 1, 0, 0, 20, 20, 0), status.size, /^frame size 9000x10 is not between/);
  // The other entry points.
  expectFail('process, frame > buffer', core._au_tracker_process(h, 4096, 4096, 1), status.size, /^a 4096x4096 frame of 1 channels needs 16777216 bytes/);
  expectFail('process, channels', core._au_tracker_process(h, W, H, 2), status.size, /^channels must be 1 \(gray\) or 4 \(RGBA\), not 2$/);
  expectFail('set_option, NaN', core._au_tracker_set_option(h, coreAbi(core).options.keepThreshold, NaN), status.args, /^tracker option values must be finite numbers$/);
  expectFail('set_option, scale factor', core._au_tracker_set_option(h, coreAbi(core).options.detectorScaleFactor, 3), status.args, /^detectorScaleFactor must be over 1 and at most 2$/);
  expectFail('set_intrinsics', core._au_tracker_set_intrinsics(h, -1, 500, 320, 240), status.args, /^intrinsics need finite fx > 0, fy > 0, cx and cy \(pixels\)$/);
  expectFail('frame_buffer, 0 wide', core._au_tracker_frame_buffer(h, 0, 10, 4), 0, /^frame size 0x10 is not between/);
  expectFail('frame_buffer, channels', core._au_tracker_frame_buffer(h, 10, 10, 3), 0, /^channels must be 1/);
  const blank = new Uint8Array(W * H * 4).fill(128);
  tracker.process(blank, W, H); // no face
  expectFail('crop, no face', core._au_tracker_crop(h, W, H, 4, 64), 0, /^no face in the last frame to crop$/);
  const img = samplePhoto(6);
  tracker.reset();
  assert.ok(tracker.process(img.data, img.width, img.height).face);
  expectFail('crop, size', core._au_tracker_crop(h, img.width, img.height, 4, 4), 0, /^crop size 4 is not 16 to 512$/);
  expectFail('crop, channels', core._au_tracker_crop(h, img.width, img.height, 3, 64), 0, /^channels must be 1/);
  // A tracker without models.
  const bare = core._au_tracker_create();
  try {
    assert.ok(core._au_tracker_frame_buffer(bare, W, H, 4));
    assert.equal(core._au_tracker_fit_box(bare, W, H, 4, 10, 10, 20, 20, 1), status.notReady);
    assert.equal(error(bare), 'tracker models are not loaded');
    assert.equal(core._au_tracker_set_option(bare, 9999, 0), status.args);
    assert.equal(core._au_tracker_process(bare, W, H, 4), status.notReady);
    assert.equal(error(bare), 'tracker models are not loaded');
    assert.equal(core._au_tracker_load_sdm(bare, 0, 0), status.model);
    assert.equal(error(bare), 'SDM model: the file is empty');
    assert.equal(core._au_tracker_load_detector(bare, 0, 0), status.model);
    assert.equal(error(bare), 'face detector: the file is empty');
  } finally {
    core._au_tracker_destroy(bare);
  }
  // Calls without a tracker (a null handle, au_solve_pose): au_tracker_error(NULL).
  assert.equal(core._au_tracker_fit_box(0, W, H, 4, 10, 10, 20, 20, 1), status.args);
  assert.equal(error(0), 'au_tracker_fit_box: null tracker');
  assert.equal(core._au_tracker_process(0, W, H, 4), status.args);
  assert.equal(error(0), 'au_tracker_process: null tracker');
  const out = core._malloc(coreAbi(core).poseSize * 4), pts = core._malloc(136 * 4);
  try {
    core.HEAPF32.fill(NaN, pts >> 2, (pts >> 2) + 136);
    assert.equal(core._au_solve_pose(pts, 640, 480, out), status.args);
    assert.equal(error(0), 'au_solve_pose: no pose (non-finite or degenerate landmarks)');
    assert.equal(core._au_solve_pose(pts, 0, 480, out), status.args);
    assert.match(error(0), /^au_solve_pose: image size 0x480 is not between 1x1 and 8192x8192$/);
  } finally {
    core._free(out);
    core._free(pts);
  }
  // The JS API passes the core's reasons on.
  assert.throws(() => tracker.fitBox(new Uint8Array(W * H), W, H, [0, 0, 2, 2]), coded('BAD_ARGUMENT', /^fitBox failed \(-1\): box must be finite/));
  tracker.reset();
  assert.ok(tracker.process(img.data, img.width, img.height).face, 'still tracks after the failed calls');
});
