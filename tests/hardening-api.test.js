// Hardening (issue 8), Node: bad inputs through the JS API and the CLI each give a clear, specific
// error (the CLI: exit 1, one line naming the file and the reason), and leave everything usable:
// the other inputs of the same call are still written, a good call afterwards works.
//   API: corrupt/truncated model bytes (SDM, detector, AU model), 1x1 and 4K frames (a real face in
//        a 3840x2160 frame is found), wrong buffer sizes, NaN/inf boxes and landmarks, empty images,
//        avatars that are not glTF, have no morph targets, are truncated or over the size limit.
//   CLI: zero-byte, text named .mp4, truncated MP4 (index missing; data cut), audio only, MPEG-4
//        Part 2 (ffmpeg decodes it: written), no face (testsrc: written, with a note), a 1x1 image;
//        `export` with a not-glTF, a folder, a no-morph-target, a truncated, an over-size and a
//        missing avatar, and a video without a face.
// Media files are generated with ffmpeg from a sample photo (no ../shared needed).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { tinyGlb, writeTestAvatars } from './helpers/gltf.js';
import { ROOT, SKIP_FFMPEG, samplePhoto, warpFrame, writeFaceClip } from './helpers/fixtures.js';
import { createFaceTracker, solveHeadPose } from '../web/src/faceTracker.js';
import { createAumotion } from '../web/src/pipeline.js';
import { createAuRegressor } from '../web/src/auRegressor.js';
import { loadAvatar } from '../web/src/avatarRig.js';
import { exportAnimationGlb } from '../web/src/animationExporter.js';
import { MAX_AVATAR_BYTES } from '../web/src/avatarBinding.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { loadCore } from '../web/src/core.js';

const CLI = join(ROOT, 'bin', 'aumotion.js');
const run = (...args) => spawnSync(process.execPath, [CLI, ...args], { encoding: 'utf8', maxBuffer: 1 << 26 });
const text = (s) => new TextEncoder().encode(s);
const models = (name) => new Uint8Array(readFileSync(join(ROOT, 'models', name)));

// ---- models -------------------------------------------------------------------------------------

/** An assert.throws/rejects validator: an AumotionError with `code` whose message matches `pattern`. */
const coded = (code, pattern) => (e) => e instanceof AumotionError && e.code === code && pattern.test(e.message);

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

// ---- frames -------------------------------------------------------------------------------------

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
    const frame = warpFrame(img, { a: s, b: 0, tx: cx - s * W * 0.6, ty: cy - s * H * 0.4 }, W, H);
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
    assert.throws(() => tracker.process(null, 2, 2), coded('BAD_ARGUMENT', /must be a Uint8Array/));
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

// ---- avatars ------------------------------------------------------------------------------------


const ONE_FRAME = [{ index: 0, time: 0, face: true, confidence: 1, box: [0, 0, 1, 1], landmarks: null, aus: new Array(24).fill(0.5), pose: { quaternion: [0, 0, 0, 1], yawPitchRoll: [0, 0, 0], translation: [0, 0, -500] } }];

test('API: avatars that are not glTF, have no morph targets, are truncated or too large: loadAvatar and exportAnimationGlb, one message each', async () => {
  const good = await tinyGlb(['jawOpen', 'eyeBlinkLeft']);
  const noMorph = await tinyGlb();
  const notGltf = (what) => new RegExp(`^The avatar file is not a glTF 3D model \\(\\.glb or \\.gltf\\)${what}\\. Export the avatar as glTF 2\\.0 with its blend shapes \\(morph targets\\)\\.$`);
  const cases = [
    ['text', text('this is not a 3D model'), 'NOT_GLTF', notGltf('')],
    ['empty', new Uint8Array(0), 'NOT_GLTF', notGltf(': it is empty')],
    ['JPEG', readFileSync(samplePhoto(1).path), 'NOT_GLTF', notGltf(': it looks like a JPEG image')],
    ['no morph targets', noMorph, 'NO_MORPH_TARGETS', /^The avatar file has no morph targets \(blend shapes\), so its face cannot move\. aumotion needs ARKit blend-shape names such as eyeBlinkLeft, .+\.$/],
    ['truncated', good.subarray(0, good.length >> 1), 'PARSE', new RegExp(`^The avatar file is a truncated GLB file: its header says ${good.length} bytes, but the file has only ${good.length >> 1}\\. Download or export it again\\.$`)],
    ['GLB magic, 10 bytes', good.subarray(0, 10), 'PARSE', /^The avatar file is a truncated GLB file: it has only 10 bytes, less than a GLB header\. Download or export it again\.$/],
    ['GLB magic, garbage', Uint8Array.from([0x67, 0x6c, 0x54, 0x46, 2, 0, 0, 0, 44, 0, 0, 0, ...new Array(32).fill(7)]), 'PARSE', /^The avatar file looks like a GLB file but could not be read: .+/],
  ];
  // The rig and the exporter read avatars through one binding (avatarBinding.js): the same error, code and message.
  const same = (code, message, what) => (e) => {
    assert.ok(e instanceof AumotionError, `${what}: expected an AumotionError, got ${e}`);
    assert.equal(e.code, code, `${what}: ${e.message}`);
    assert.match(e.message, message, what);
    return true;
  };
  for (const [what, bytes, code, message] of cases) {
    await assert.rejects(loadAvatar(bytes), same(code, message, `loadAvatar: ${what}`));
    await assert.rejects(exportAnimationGlb({ avatar: bytes, frames: ONE_FRAME, fps: 30 }), same(code, message, `exportAnimationGlb: ${what}`));
  }
  // Over the size limit (a small maxBytes stands in for a huge file): refused before parsing.
  const over100 = new RegExp(`^The avatar file is ${good.length} bytes; avatars are limited to 100 bytes\\.$`);
  const namedOver100 = new RegExp(`^The avatar "big\\.glb" is ${good.length} bytes; avatars are limited to 100 bytes\\.$`);
  for (const [what, source, message] of [['bytes', good, over100], ['Blob', new Blob([good]), over100], ['File', new File([good], 'big.glb'), namedOver100]]) {
    await assert.rejects(loadAvatar(source, { maxBytes: 100 }), same('TOO_LARGE', message, `loadAvatar TOO_LARGE: ${what}`));
    await assert.rejects(exportAnimationGlb({ avatar: source, frames: ONE_FRAME, maxBytes: 100 }), same('TOO_LARGE', message, `exportAnimationGlb TOO_LARGE: ${what}`));
  }
  // The default limit is the one MAX_AVATAR_BYTES (64 MB) for both, checked on the size before any byte is read.
  const huge = { size: MAX_AVATAR_BYTES + 1024 * 1024, name: 'huge.glb', arrayBuffer: () => assert.fail('read a file over the limit') };
  const hugeMessage = /^The avatar "huge\.glb" is 65\.0 MB; avatars are limited to 64\.0 MB\.$/;
  await assert.rejects(loadAvatar(huge), same('TOO_LARGE', hugeMessage, 'loadAvatar: default limit'));
  await assert.rejects(exportAnimationGlb({ avatar: huge, frames: ONE_FRAME }), same('TOO_LARGE', hugeMessage, 'exportAnimationGlb: default limit'));
  // Usable afterwards: the good avatar loads and exports.
  const rig = await loadAvatar(good);
  assert.deepEqual(rig.supported, ['eyeBlinkLeft', 'jawOpen']);
  const glb = await exportAnimationGlb({ avatar: good, frames: ONE_FRAME, fps: 30 });
  assert.ok(glb.length > good.length);
});

// ---- CLI ----------------------------------------------------------------------------------------

const ffmpeg = (...args) => {
  const r = spawnSync('ffmpeg', ['-v', 'error', '-y', ...args], { maxBuffer: 1 << 28 });
  assert.equal(r.status, 0, String(r.stderr));
};

/** A clip of sample6's face, moving a little (the tests' synthetic clip), H.264. */
const faceClip = (path, opts) => writeFaceClip(path, opts);

const cut = (from, to, fraction) => writeFileSync(to, readFileSync(from).subarray(0, Math.floor(readFileSync(from).length * fraction)));

/** The stderr lines of a run, each checked to be one line naming `file`. */
function lineFor(stderr, file) {
  const lines = stderr.trim().split('\n').filter((l) => l.includes(file));
  assert.equal(lines.length, 1, `one line for ${file}:\n${stderr}`);
  return lines[0];
}

test('CLI track: bad inputs exit 1 with one line each (file and reason); the other inputs are still written', { skip: SKIP_FFMPEG, timeout: 240_000 }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-hardening-cli-'));
  try {
    const p = (name) => join(dir, name);
    faceClip(p('face.mp4'), { n: 10 });
    faceClip(p('face-faststart.mp4'), { n: 10, faststart: true });
    writeFileSync(p('empty.mp4'), '');
    writeFileSync(p('text.mp4'), 'this is a text file named like a video\n');
    cut(p('face.mp4'), p('cut-index.mp4'), 0.3); // moov atom at the end: cut off
    cut(p('face-faststart.mp4'), p('cut-data.mp4'), 0.3); // moov first: the frames are cut off
    ffmpeg('-f', 'lavfi', '-i', 'sine=frequency=440:duration=1', p('audio.mp4'));
    ffmpeg('-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=10:duration=1', '-pix_fmt', 'yuv420p', p('noface.mp4'));
    ffmpeg('-i', p('face.mp4'), '-c:v', 'mpeg4', '-q:v', '3', p('mpeg4.mp4')); // MPEG-4 Part 2: browsers refuse it, ffmpeg decodes it
    const onePx = spawnSync('ffmpeg', ['-v', 'error', '-y', '-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', '1x1', '-i', 'pipe:0', '-frames:v', '1', p('one.png')], { input: Buffer.alloc(4, 128) });
    assert.equal(onePx.status, 0, String(onePx.stderr));
    const out = p('out') + '/';
    const inputs = ['empty.mp4', 'text.mp4', 'cut-index.mp4', 'cut-data.mp4', 'audio.mp4', 'missing.mp4', 'noface.mp4', 'mpeg4.mp4', 'one.png', 'face.mp4'];
    const t0 = performance.now();
    const r = run('track', ...inputs.map(p), '-o', out);
    const secs = (performance.now() - t0) / 1000;
    assert.equal(r.status, 1, r.stderr);
    const expected = {
      'empty.mp4': /: the file is empty \[EMPTY\]$/,
      'text.mp4': /: not a readable image or video: the file contains text \[NOT_MEDIA\]$/,
      'cut-index.mp4': /: the MP4\/MOV file is truncated or incomplete: its index \(the moov atom\) is missing.* \[TRUNCATED\]$/,
      'cut-data.mp4': /: the video is truncated \(the file ends early\): not one of its frames could be decoded \[TRUNCATED\]$/,
      'audio.mp4': /: the file has no video track \[NO_VIDEO\]$/,
      'missing.mp4': /: no such file \[NOT_FOUND\]$/,
    };
    for (const [file, reason] of Object.entries(expected)) {
      const line = lineFor(r.stderr, file);
      assert.ok(line.startsWith(`aumotion: ${p(file)}: `), line);
      assert.match(line, reason);
      assert.ok(!existsSync(join(out, file.replace('.mp4', '.json'))), `nothing written for ${file}`);
    }
    // Written: the MPEG-4 Part 2 clip (with its face), the no-face clip and the 1x1 image (with a note).
    const doc = (name) => JSON.parse(readFileSync(join(out, `${name}.json`), 'utf8'));
    assert.ok(doc('face').summary.framesWithFace >= 8, `face.mp4: ${doc('face').summary.framesWithFace} frames with a face`);
    assert.equal(doc('mpeg4').frames.length, 10);
    assert.ok(doc('mpeg4').summary.framesWithFace >= 8, 'the MPEG-4 Part 2 clip is tracked like the H.264 one');
    assert.equal(doc('noface').frames.length, 10);
    assert.equal(doc('noface').summary.framesWithFace, 0);
    assert.match(lineFor(r.stderr, 'noface.mp4'), /note: no face was found in any of its 10 frames$/);
    assert.deepEqual([doc('one').source.width, doc('one').source.height, doc('one').frames[0].face], [1, 1, false]);
    assert.match(lineFor(r.stderr, 'one.png'), /note: no face was found in the image$/);
    assert.equal(r.stderr.trim().split('\n').length, Object.keys(expected).length + 2, r.stderr);
    console.log(`# CLI track, ${inputs.length} inputs: ${secs.toFixed(1)} s`);

    // A truncated file whose first frames survive: refused too (no half track), with the counts.
    faceClip(p('long.mp4'), { n: 40, faststart: true });
    cut(p('long.mp4'), p('cut-late.mp4'), 0.85);
    const late = run('track', p('cut-late.mp4'), '-o', p('late.json'));
    assert.equal(late.status, 1);
    assert.match(late.stderr, /cut-late\.mp4: the video is truncated \(the file ends early\): only \d+ of its 40 frames could be decoded \[TRUNCATED\]$/m);
    assert.ok(!existsSync(p('late.json')));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('CLI export: a bad avatar or a video without a face exits 1 with one line, nothing written; a good export afterwards works', { skip: SKIP_FFMPEG, timeout: 240_000 }, async () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-hardening-export-'));
  try {
    const p = (name) => join(dir, name);
    faceClip(p('face.mp4'), { n: 6 });
    ffmpeg('-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=10:duration=1', '-pix_fmt', 'yuv420p', p('noface.mp4'));
    writeFileSync(p('not-a-glb.txt'), 'a text file, not an avatar');
    const good = await writeTestAvatars(dir, MAX_AVATAR_BYTES + 1024 * 1024); // huge.glb: just over the limit
    mkdirSync(p('folder.glb'));
    // The avatar binding's messages (the same as the rig's and the page's), after the path; the code last.
    const cases = [
      ['not-a-glb.txt', /: The avatar "not-a-glb\.txt" is not a glTF 3D model \(\.glb or \.gltf\)\. Export the avatar as glTF 2\.0 with its blend shapes \(morph targets\)\. \[NOT_GLTF\]$/],
      ['folder.glb', /: The avatar "folder\.glb" is not a glTF 3D model \(\.glb or \.gltf\): it is a folder\. .+ \[NOT_GLTF\]$/],
      ['no-morphs.glb', /: The avatar "no-morphs\.glb" has no morph targets \(blend shapes\), so its face cannot move\. .+ \[NO_MORPH_TARGETS\]$/],
      ['truncated.glb', /: The avatar "truncated\.glb" is a truncated GLB file: its header says \d+ bytes, but the file has only \d+\. Download or export it again\. \[PARSE\]$/],
      ['huge.glb', /: The avatar "huge\.glb" is 65\.0 MB; avatars are limited to 64\.0 MB\. \[TOO_LARGE\]$/],
      ['nope.glb', /: The avatar "nope\.glb" could not be read \(no such file\)\. \[NOT_FOUND\]$/],
    ];
    for (const [avatar, pattern] of cases) {
      const r = run('export', p('face.mp4'), '-o', p('out.glb'), '--avatar', p(avatar));
      assert.equal(r.status, 1, `${avatar}: ${r.stderr}`);
      assert.equal(r.stderr.trim().split('\n').length, 1, r.stderr);
      assert.ok(r.stderr.startsWith(`aumotion: ${p(avatar)}: The avatar "${avatar}" `), r.stderr);
      assert.match(r.stderr.trim(), pattern);
      assert.ok(!existsSync(p('out.glb')), `nothing written for ${avatar}`);
    }
    const none = run('export', p('noface.mp4'), '-o', p('out.glb'));
    assert.equal(none.status, 1);
    assert.match(none.stderr.trim(), /^aumotion: .*noface\.mp4: no face was found in any of its 10 frames, so there is nothing to animate \(nothing written\) \[NO_FACE\]$/);
    assert.ok(!existsSync(p('out.glb')));
    const bad = run('export', p('not-a-glb.txt'), '-o', p('out.glb'));
    assert.equal(bad.status, 1);
    assert.match(bad.stderr.trim(), /^aumotion: .*not-a-glb\.txt: not a readable image or video: the file contains text \[NOT_MEDIA\]$/);
    // A good export still works.
    const ok = run('export', p('face.mp4'), '-o', p('out.glb'), '--avatar', p('own.glb'));
    assert.equal(ok.status, 0, ok.stderr);
    assert.ok(readFileSync(p('out.glb')).length > good.length);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
