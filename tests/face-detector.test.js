// The CNN face detector (web/src/faceDetector.js + models/face_detector.onnx) on data a fresh clone has:
// the npm-shipped face-api demo photos (MIT) with reference faces in models/detector/sample_faces.json
// (MediaPipe's mesh mapped to the 68-point box, see models/detector/sample_faces.py). Checks recall on
// tight crops and on rotated / dark versions made from them, box accuracy, no detections on face-free
// images and agreement with the Python twin (models/face_detector.testvectors.json). Its time per
// frame is measured in `npm run bench`, not here.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync, statSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { join } from 'node:path';
import jpeg from 'jpeg-js';
import { PNG } from 'pngjs';
import { createFaceDetector, detectorInputSize, acquireStarts, refinedStarts, mirroredStart, mirrorFrame, ZOOM_OUT, CONFIDENT_FIT } from '../web/src/faceDetector.js';
import { createAumotion, Aumotion, detectAndAcquire } from '../web/src/pipeline.js';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { ROOT, warpFrame, HAVE_FFMPEG, SKIP_FFMPEG } from './helpers/fixtures.js';
import { crop, tightCrop, iou, hits, lcg, darken } from './helpers/faceImages.js';

const REF = JSON.parse(readFileSync(join(ROOT, 'models', 'detector', 'sample_faces.json'), 'utf8'));
const VECTORS = JSON.parse(readFileSync(join(ROOT, 'models', 'face_detector.testvectors.json'), 'utf8'));
const detector = await createFaceDetector({ threads: 1 });
const tracker = await createFaceTracker();

const photos = new Map();
function photo(rel) {
  if (!photos.has(rel)) photos.set(rel, jpeg.decode(readFileSync(join(ROOT, rel)), { useTArray: true, formatAsRGBA: true }));
  return photos.get(rel);
}
const FACES = Object.entries(REF.images).flatMap(([rel, im]) => im.faces.map((f) => ({ rel, ...f })));

test('the model is small and the references load', () => {
  assert.ok(statSync(join(ROOT, 'models', 'face_detector.onnx')).size < 512 * 1024, 'model < 512 KB');
  assert.ok(FACES.length >= 15, `reference faces: ${FACES.length}`);
  assert.deepEqual(detectorInputSize(640, 480), { s: 0.25, rw: 160, rh: 120, pw: 160, ph: 128 });
});

test('agrees with the Python twin (models/detector/detector_runtime.py) on the same pixels', async () => {
  // VECTORS.cases: deterministic LCG frames with a face crop (PNG: the same pixels on both sides) pasted in
  assert.ok(VECTORS.cases.length >= 3);
  for (const c of VECTORS.cases) {
    const face = PNG.sync.read(Buffer.from(c.png, 'base64'));
    const W = c.width, H = c.height, data = new Uint8Array(W * H * 4);
    const r = lcg(c.seed);
    for (let i = 0; i < data.length; i++) { const v = Math.floor(r() * 256); data[i] = (i & 3) === 3 ? 255 : v; } // one draw per byte, as make_testvectors.py
    for (let j = 0; j < face.height; j++) data.set(face.data.subarray(j * face.width * 4, (j + 1) * face.width * 4), ((c.at[1] + j) * W + c.at[0]) * 4);
    const dets = await detector.detect(data, W, H);
    assert.ok(dets.length >= 1, `${c.photo}: a face`);
    const want = c.python[0], got = dets[0];
    for (let k = 0; k < 4; k++) assert.ok(Math.abs(got.box[k] - want.box[k]) <= 0.02 * want.box[2] + 0.5, `${c.photo} box[${k}] ${got.box[k].toFixed(2)} vs Python ${want.box[k].toFixed(2)}`);
    assert.ok(Math.abs(got.score - want.score) < 0.02, `score ${got.score} vs ${want.score}`);
    assert.ok(Math.abs(got.roll - want.roll) < 0.03, `roll ${got.roll} vs ${want.roll}`);
    assert.equal(got.refined, want.refined);
  }
});

test('the refinement session is made on the first refined detection; a failure there is a coded error, retried', async () => {
  const c = VECTORS.cases.find((v) => v.python[0].refined);
  assert.ok(c, 'a test-vector case whose best detection is refined');
  const face = PNG.sync.read(Buffer.from(c.png, 'base64'));
  const W = c.width, H = c.height, data = new Uint8Array(W * H * 4);
  for (let j = 0; j < face.height; j++) data.set(face.data.subarray(j * face.width * 4, (j + 1) * face.width * 4), ((c.at[1] + j) * W + c.at[0]) * 4);
  let made = 0, fail = true;
  const { FaceDetector } = await import('../web/src/faceDetector.js');
  const lazy = new FaceDetector(detector._session, {
    minBoxSide: detector.minBoxSide,
    createRefineSession: async () => { made++; if (fail) throw new Error('no memory'); return detector._refiner(); },
  });
  assert.equal((await lazy.detect(new Uint8Array(W * H * 4), W, H)).length, 0);
  assert.equal(made, 0, 'a frame with nothing to refine makes no session');
  await assert.rejects(lazy.detect(data, W, H), (e) => e.code === 'MODEL' && /refinement session/.test(e.message));
  fail = false;
  const dets = await lazy.detect(data, W, H);
  assert.equal(made, 2, 'tried again after the failure, then kept');
  await lazy.detect(data, W, H);
  assert.equal(made, 2, 'made once');
  assert.equal(dets[0].refined, true);
});

test('takes the box rule from the core it is given (createFaceDetector({ core }), as createAumotion passes its tracker\'s), else the package\'s', async () => {
  const { coreAbi, loadCore } = await import('../web/src/core.js');
  const abi = coreAbi(await loadCore());
  // A core that reports the same ABI with another smallest box: a build of the core with another rule.
  const json = new TextEncoder().encode(JSON.stringify({ ...abi, minBoxSide: abi.minBoxSide + 37 }) + '\0');
  const other = { HEAPU8: Uint8Array.from([0, ...json]), _au_abi_json: () => 1 };
  const given = await createFaceDetector({ core: Promise.resolve(other) });
  assert.equal(given.minBoxSide, abi.minBoxSide + 37);
  assert.equal(detector.minBoxSide, abi.minBoxSide, 'no core given: the package\'s');
  await given.dispose();
});

test('makes the SDM starts the Python twin makes from the same detections (acquireStarts)', () => {
  // VECTORS.starts: detection lists across the score thresholds, refined or not, rolled, and what
  // detector_runtime.py acquire_starts() made of them (the evaluation's starts are the pipeline's).
  assert.ok(VECTORS.starts.length >= 4);
  // Also without the sweeps (a deferred refinement's first try) and refinedStarts() (its second).
  for (const [n, c] of VECTORS.starts.entries()) {
    const kinds = { python: acquireStarts(c.detections), no_sweeps: acquireStarts(c.detections, undefined, undefined, { sweeps: false }), refined: refinedStarts(c.detections[0], c.detections.slice(1)) };
    for (const [kind, got] of Object.entries(kinds)) {
      const wants = c[kind];
      assert.equal(got.length, wants.length, `list ${n} ${kind}: ${got.length} starts vs Python ${wants.length}`);
      got.forEach((st, k) => {
        const want = wants[k];
        assert.ok(Math.abs(st.roll - want.roll) < 1e-5, `list ${n} ${kind} start ${k}: roll ${st.roll} vs ${want.roll}`);
        for (let q = 0; q < 4; q++) assert.ok(Math.abs(st.upright[q] - want.upright[q]) < 1e-4, `list ${n} ${kind} start ${k}: upright[${q}] ${st.upright[q]} vs ${want.upright[q]}`);
      });
    }
  }
});

test('mirroredStart maps a fit on the mirrored frame back as the Python twin does, and agrees with a fit on the frame itself', async () => {
  for (const c of VECTORS.mirrored) {
    const got = mirroredStart(c.landmarks, c.width);
    assert.ok(Math.abs(got.roll - c.python.roll) < 1e-5, `roll ${got.roll} vs ${c.python.roll}`);
    got.upright.forEach((v, q) => assert.ok(Math.abs(v - c.python.upright[q]) < 1e-3, `upright[${q}] ${v} vs ${c.python.upright[q]}`));
  }
  // A photo and its mirror image: the start mapped back from the mirrored fit lies on the fit of the photo itself.
  const f = FACES[0], img = crop(photo(f.rel), f.box[0] - 0.4 * f.box[2], f.box[1] - 0.4 * f.box[3], 1.8 * f.box[2], 1.8 * f.box[3]);
  const fitOn = async (data) => {
    tracker.reset();
    const d = await detector.detect(data, img.width, img.height);
    const r = tracker.acquire(data, img.width, img.height, acquireStarts(d));
    assert.ok(r.face, 'a face');
    return Float32Array.from(r.landmarks);
  };
  const own = await fitOn(img.data), mirrored = mirrorFrame(img.data, img.width, img.height);
  assert.equal(mirrored[0], img.data[4 * (img.width - 1)]);
  assert.equal(mirrorFrame(img.data, img.width, img.height, new Uint8Array(8)).length, img.width * img.height * 4, 'a buffer of another size is not reused');
  assert.equal(mirrorFrame(img.data, img.width, img.height, mirrored), mirrored, 'one of the frame\'s size is');
  const back = mirroredStart(await fitOn(mirrored), img.width), here = mirroredStart(mirroredLandmarks(own, img.width), img.width);
  const iod = Math.hypot(own[90] - own[72], own[91] - own[73]);
  assert.ok(Math.abs(back.roll - here.roll) < 0.1, `roll ${back.roll} vs ${here.roll}`);
  back.upright.forEach((v, q) => assert.ok(Math.abs(v - here.upright[q]) < 0.15 * iod, `upright[${q}] ${v.toFixed(1)} vs ${here.upright[q].toFixed(1)}`));
});

// The photo's own fit as if fitted on its mirror image (x -> w - 1 - x; only the eye corners 36/45 are read as such).
function mirroredLandmarks(l, width) {
  const m = Float32Array.from(l);
  for (let k = 0; k < 68; k++) m[2 * k] = width - 1 - l[2 * k];
  [m[72], m[73], m[90], m[91]] = [m[90], m[91], m[72], m[73]];
  return m;
}

test('deferRefine: a detection that needs refining comes back unrefined and refinable, and refineDetection() refines it as detect() does', async () => {
  let deferred = 0;
  for (const c of VECTORS.cases) {
    const face = PNG.sync.read(Buffer.from(c.png, 'base64'));
    const W = c.width, H = c.height, data = new Uint8Array(W * H * 4);
    const r = lcg(c.seed);
    for (let i = 0; i < data.length; i++) { const v = Math.floor(r() * 256); data[i] = (i & 3) === 3 ? 255 : v; }
    for (let j = 0; j < face.height; j++) data.set(face.data.subarray(j * face.width * 4, (j + 1) * face.width * 4), ((c.at[1] + j) * W + c.at[0]) * 4);
    const now = await detector.detect(data, W, H), later = await detector.detect(data, W, H, { deferRefine: true });
    assert.equal(later.length, now.length);
    if (!now[0].refined) {
      assert.equal(later[0].refined, false);
      assert.equal(later[0].refinable, false, `${c.photo}: nothing to refine`);
      continue;
    }
    deferred++;
    assert.equal(later[0].refined, false);
    assert.equal(later[0].refinable, true);
    assert.deepEqual(later[0].box, now[0].first.box);
    assert.deepEqual(await detector.refineDetection(data, W, H, later[0]), { ...now[0] });
  }
  assert.ok(deferred >= 1, 'a test-vector face whose refinement is deferred');
  await assert.rejects(detector.refineDetection(new Uint8Array(4), 2, 2, {}), (e) => e.code === 'BAD_ARGUMENT');
  await assert.rejects(detector.refineDetection(new Uint8Array(16), 2, 2, {}), (e) => e.code === 'BAD_ARGUMENT' && /detection/.test(e.message));
});

test('finds every tight-cropped face (forehead cut), with an accurate landmark box', async () => {
  let hit = 0;
  const ious = [];
  for (const f of FACES) {
    const c = tightCrop(photo(f.rel), f.box);
    const gt = [f.box[0] - c.x, f.box[1] - c.y, f.box[2], f.box[3]];
    const dets = await detector.detect(c.data, c.width, c.height);
    const best = Math.max(0, ...dets.map((d) => iou(d.box, gt)));
    if (best >= 0.5) hit++;
    ious.push(best);
  }
  const mean = ious.reduce((a, b) => a + b, 0) / ious.length;
  assert.ok(hit >= FACES.length - 1, `tight crops: ${hit}/${FACES.length} found with IoU >= 0.5`);
  assert.ok(mean >= 0.65, `mean IoU with the reference landmark box ${mean.toFixed(3)}`);
});

test('finds faces rolled by +-30 deg and estimates the roll', async (t) => {
  let hit = 0, n = 0;
  const rollErr = [];
  for (const [k, f] of FACES.entries()) {
    const img = photo(f.rel);
    const side = 2.2 * Math.max(f.box[2], f.box[3]);
    const cx = f.box[0] + f.box[2] / 2, cy = f.box[1] + f.box[3] / 2;
    const angle = (k % 2 ? 30 : -30) * Math.PI / 180;
    const S = Math.round(side), a = Math.cos(angle), b = Math.sin(angle);
    // frame -> source: rotate about the output centre by `angle`, centred on the face
    const tx = cx - (a * S / 2 - b * S / 2), ty = cy - (b * S / 2 + a * S / 2);
    const data = warpFrame(img, { a, b, tx, ty }, S, S);
    const dets = await detector.detect(data, S, S);
    n++;
    const d = dets.find((q) => Math.hypot(q.box[0] + q.box[2] / 2 - S / 2, q.box[1] + q.box[3] / 2 - S / 2) < 0.3 * f.box[2]);
    if (!d) continue;
    hit++;
    const eyeRoll = Math.atan2(f.eyes[1][1] - f.eyes[0][1], f.eyes[1][0] - f.eyes[0][0]);
    // the frame is the source rotated by -angle
    let e = d.roll - (eyeRoll - angle);
    e = Math.atan2(Math.sin(e), Math.cos(e));
    rollErr.push(Math.abs(e) * 180 / Math.PI);
  }
  rollErr.sort((x, y) => x - y);
  assert.ok(hit >= n - 1, `rolled faces found: ${hit}/${n}`);
  t.diagnostic(`median roll error ${rollErr[rollErr.length >> 1]?.toFixed(1)} deg over ${rollErr.length} faces`);
  assert.ok(rollErr[rollErr.length >> 1] < 15, `median roll error ${rollErr[rollErr.length >> 1]?.toFixed(1)} deg`);
});

test('finds dark, noisy, JPEG-damaged faces', async () => {
  let hit = 0;
  for (const [k, f] of FACES.entries()) {
    const img = photo(f.rel);
    const c = crop(img, f.box[0] - 0.5 * f.box[2], f.box[1] - 0.6 * f.box[3], 2 * f.box[2], 2 * f.box[3]);
    const dark = darken(c, k + 1);
    const gt = [f.box[0] - c.x, f.box[1] - c.y, f.box[2], f.box[3]];
    const dets = await detector.detect(dark.data, dark.width, dark.height);
    if (dets.some((d) => hits(d.box, gt))) hit++;
  }
  assert.ok(hit >= FACES.length - 1, `dark faces found: ${hit}/${FACES.length}`);
});

test('no face acquired in face-free images: noise, gradients, photo regions without a face (raw detections rejected by the SDM gate)', async (t) => {
  const frames = [];
  const r = lcg(7), noise = new Uint8Array(640 * 480 * 4);
  for (let i = 0; i < noise.length; i++) noise[i] = (i & 3) === 3 ? 255 : Math.floor(r() * 256);
  frames.push(['uniform noise', { width: 640, height: 480, data: noise }]);
  const grad = new Uint8Array(640 * 480 * 4);
  for (let i = 0; i < 640 * 480; i++) { const x = i % 640, y = (i / 640) | 0; grad.set([x * 0.4, y * 0.5, 128 + 0.2 * (x - y), 255], i * 4); }
  frames.push(['gradient', { width: 640, height: 480, data: grad }]);
  // 480x360 windows of the photos that stay clear of every reference face (grown 2x)
  for (const [rel, im] of Object.entries(REF.images)) {
    const img = photo(rel);
    for (let y = 0; y + 360 <= im.height; y += 300) {
      for (let x = 0; x + 480 <= im.width; x += 360) {
        const clear = im.faces.every(({ box: [bx, by, bw, bh] }) => bx + 1.5 * bw < x || bx - 0.5 * bw > x + 480 || by + 1.5 * bh < y || by - 1.0 * bh > y + 360);
        if (clear && y > 0.3 * im.height) frames.push([`${rel.split('/').pop()} @${x},${y}`, crop(img, x, y, 480, 360)]);
      }
    }
  }
  const found = [], acquired = [];
  let raw = 0;
  for (const [name, f] of frames) {
    for (const zoomOut of [1, ZOOM_OUT]) { // both passes: the pipeline runs the zoomed-out one when the plain one finds nothing
      const dets = await detector.detect(f.data, f.width, f.height, { zoomOut });
      raw += dets.length;
      if (dets.length) found.push(`${name}${zoomOut > 1 ? ' zoomed out' : ''}: ${dets.map((d) => d.score.toFixed(2)).join(',')}`);
      tracker.reset();
      if (!tracker.track(f.data, f.width, f.height).face && dets.length && tracker.acquire(null, f.width, f.height, acquireStarts(dets)).face) acquired.push(`${name} (zoomOut ${zoomOut})`);
    }
  }
  t.diagnostic(`raw detections (before the SDM gate) in ${frames.length} face-free frames: ${raw} (${found.length} frames)`);
  assert.ok(frames.length >= 10, `face-free frames: ${frames.length}`);
  assert.equal(acquired.length, 0, `faces acquired in face-free frames: ${acquired.join('; ')}`);
});

test('acquire from a detection, keep tracking as the face slides half out of the frame, re-acquire after a loss with one detection', async () => {
  const W = 640, H = 480;
  // Each reference face centred in a 640x480 frame: detect, then acquire (the SDM gate decides).
  let acquiredFaces = 0, first = null;
  for (const f of FACES) {
    const frame = warpFrame(photo(f.rel), { a: 1, b: 0, tx: f.box[0] + f.box[2] / 2 - W / 2, ty: f.box[1] + f.box[3] / 2 - H / 2 }, W, H);
    tracker.reset();
    assert.equal(tracker.track(frame, W, H).face, false, 'nothing tracked yet');
    const r = tracker.acquire(null, W, H, acquireStarts(await detector.detect(frame, W, H)));
    // the acquired face is the centred one
    if (r.face && Math.hypot(r.box[0] + r.box[2] / 2 - W / 2, r.box[1] + r.box[3] / 2 - H / 2) < 0.3 * f.box[2]) {
      acquiredFaces++;
      first ??= f;
    }
  }
  assert.ok(acquiredFaces >= 0.75 * FACES.length, `acquired from one detection: ${acquiredFaces}/${FACES.length}`);
  const f = first, img = photo(f.rel), cx = f.box[0] + f.box[2] / 2, cy = f.box[1] + f.box[3] / 2;
  // frame -> photo: a pan that starts with the face centred and ends with its centre near the right edge
  const frameAt = (dx) => warpFrame(img, { a: 1, b: 0, tx: cx - W / 2 - dx, ty: cy - H / 2 }, W, H);
  tracker.reset();
  let frame = frameAt(0);
  tracker.track(frame, W, H);
  let dets = await detector.detect(frame, W, H);
  assert.equal(tracker.acquire(null, W, H, acquireStarts(dets)).face, true, 'acquired from the detection');
  const steps = 14;
  for (let k = 1; k <= steps; k++) {
    const dx = (k / steps) * (W / 2 - 0.1 * f.box[2]);
    const r = tracker.track(frameAt(dx), W, H);
    assert.equal(r.face, true, `tracked at pan ${dx.toFixed(0)} px (face ${((W / 2 + dx + f.box[2] / 2 - W) / f.box[2] * 100).toFixed(0)} % outside)`);
    assert.equal(r.mode, 'tracked');
  }
  // a lost frame (blank), then the face again: one detection re-acquires it
  const blank = new Uint8Array(W * H * 4).fill(40);
  assert.equal(tracker.track(blank, W, H).face, false, 'lost on a blank frame');
  frame = frameAt(0);
  assert.equal(tracker.track(frame, W, H).face, false);
  dets = await detector.detect(frame, W, H);
  assert.equal(tracker.acquire(null, W, H, acquireStarts(dets)).face, true, 're-acquired from one detection');
});

test('no face acquired in ffmpeg testsrc', { skip: SKIP_FFMPEG }, async () => {
  const r = spawnSync('ffmpeg', ['-v', 'error', '-f', 'lavfi', '-i', 'testsrc=size=640x480:rate=1', '-frames:v', '3', '-f', 'rawvideo', '-pix_fmt', 'rgba', 'pipe:1'], { maxBuffer: 1 << 26 });
  assert.equal(r.status, 0, String(r.stderr));
  for (let k = 0; k < 3; k++) {
    const frame = r.stdout.subarray(k * 640 * 480 * 4, (k + 1) * 640 * 480 * 4);
    const dets = await detector.detect(frame, 640, 480);
    assert.ok(dets.every((d) => d.score < 0.5), `testsrc frame ${k}: ${JSON.stringify(dets)}`);
    tracker.reset();
    tracker.track(frame, 640, 480);
    assert.equal(tracker.acquire(null, 640, 480, acquireStarts(dets)).face, false, `testsrc frame ${k}: a face acquired`);
  }
});

test('the zoomed-out pass is the plain pass on the frame centred on a black canvas twice its size', async () => {
  const f = FACES[0], img = photo(f.rel);
  const c = crop(img, f.box[0] - 0.3 * f.box[2], f.box[1] - 0.3 * f.box[3], 1.6 * f.box[2], 1.5 * f.box[3]);
  const W = c.width * ZOOM_OUT, H = c.height * ZOOM_OUT, ox = (W - c.width) >> 1, oy = (H - c.height) >> 1;
  const canvas = new Uint8Array(W * H * 4);
  for (let y = 0; y < c.height; y++) canvas.set(c.data.subarray(y * c.width * 4, (y + 1) * c.width * 4), ((y + oy) * W + ox) * 4);
  detector.refine = false; // the refinement samples the frame itself; compare the network's boxes
  const [a, b] = [await detector.detect(c.data, c.width, c.height, { zoomOut: ZOOM_OUT }), await detector.detect(canvas, W, H)];
  detector.refine = true;
  assert.ok(a.length >= 1 && a.length === b.length, `detections ${a.length} vs ${b.length} on the canvas`);
  a.forEach((d, i) => {
    assert.equal(d.score, b[i].score);
    assert.deepEqual(d.box.map((v, k) => +(v + (k === 0 ? ox : k === 1 ? oy : 0)).toFixed(6)), b[i].box.map((v) => +v.toFixed(6)));
  });
  await assert.rejects(detector.detect(c.data, c.width, c.height, { zoomOut: 3 }), (e) => e.code === 'BAD_ARGUMENT' && /zoomOut/.test(e.message));
});

test('a face larger than the frame (cropped inside its landmark box) is acquired through the zoomed-out pass, one detection a frame after the first', async () => {
  const aumotion = await createAumotion({ au: false });
  const calls = [];
  const detect = aumotion.detector.detect.bind(aumotion.detector);
  aumotion.detector.detect = (px, w, h, o) => { calls.push(`${o?.zoomOut ?? 1}${o?.deferRefine ? ' deferred' : ''}`); return detect(px, w, h, o); };
  try {
    let plainOnly = 0, pipeline = 0;
    for (const f of FACES) {
      // 0.7 of the landmark box: the face is 1.4x the frame, forehead and chin cut
      const [x, y, w, h] = f.box, k = 0.7, x0 = x + w * (1 - k) / 2, y0 = y + h * (1 - k) * 0.3;
      const c = crop(photo(f.rel), x0, y0, w * k, h * k), gt = [x - x0, y - y0, w, h];
      tracker.reset();
      const dets = await detector.detect(c.data, c.width, c.height);
      const r = dets.length && !tracker.track(c.data, c.width, c.height).face ? tracker.acquire(null, c.width, c.height, acquireStarts(dets)) : { face: false };
      if (r.face && iou(r.box, gt) >= 0.5) plainOnly++;
      aumotion.reset();
      const frame = await aumotion.process(c.data, c.width, c.height, 0);
      if (frame.face && iou(frame.box, gt) >= 0.5) pipeline++;
    }
    assert.ok(pipeline >= FACES.length - 3 && pipeline >= plainOnly + 3, `acquired ${pipeline}/${FACES.length} (the plain pass alone: ${plainOnly})`);
    // a face-free sequence: the first frame after reset() tries both passes (refining up front: a photo gets
    // the best first fit), later ones alternate, one detection each (refinement deferred: re-acquisition)
    const empty = new Uint8Array(320 * 240 * 4).fill(90);
    aumotion.reset();
    calls.length = 0;
    for (let i = 0; i < 4; i++) assert.equal((await aumotion.process(empty, 320, 240, i * 33)).face, false);
    // (the first frame's two passes run again on the frame flipped left-right: pipeline.js _mirroredAcquire)
    assert.deepEqual(calls, ['1', `${ZOOM_OUT}`, '1', `${ZOOM_OUT}`, '1 deferred', `${ZOOM_OUT} deferred`, '1 deferred']);
  } finally {
    await aumotion.dispose();
  }
});

test('the first frame after reset() keeps the more confident of the two passes\' fits when the plain one is unsure', async () => {
  // A stub detector and tracker: each pass returns one detection, and the fit from it scores what the
  // case says (null: no fit passes the gate; undefined: that pass detects nothing).
  const run = async (plain, zoomed) => {
    const calls = [], fit = { 1: plain, [ZOOM_OUT]: zoomed };
    const frame = { face: false, confidence: 0, pass: 0, ms: {} };
    const detector = { detect: async (px, w, h, { zoomOut }) => { calls.push(`detect ${zoomOut}`); return fit[zoomOut] === undefined ? [] : [{ score: 0.9, box: [0, 0, 10, 10], upright: [zoomOut, 0, 10, 10], roll: 0 }]; } };
    const tracker = {
      track: () => Object.assign(frame, { face: false, confidence: 0, pass: 0 }),
      acquire: (px, w, h, starts) => {
        const pass = starts[0]?.upright[0] ?? 'nothing', c = fit[pass];
        calls.push(`acquire ${pass}`);
        return Object.assign(frame, { face: c != null, confidence: c ?? 0, pass: c != null ? pass : 0 });
      },
    };
    const f = await new Aumotion(tracker, null, null, detector).process(new Uint8Array(4 * 4 * 4), 4, 4, 0);
    return { pass: f.face ? f.pass : 0, confidence: f.confidence, calls };
  };
  const sure = Math.min(1, CONFIDENT_FIT + 0.02), unsure = CONFIDENT_FIT - 0.02;
  assert.deepEqual(await run(sure, 0.999), { pass: 1, confidence: sure, calls: ['detect 1', 'acquire 1'] }); // a sure fit: one pass
  assert.deepEqual(await run(unsure, 0.999), { pass: ZOOM_OUT, confidence: 0.999, calls: ['detect 1', 'acquire 1', `detect ${ZOOM_OUT}`, `acquire ${ZOOM_OUT}`] });
  // the zoomed-out fit is worse, or there is none: the plain pass's fit again
  assert.deepEqual(await run(unsure, unsure - 0.01), { pass: 1, confidence: unsure, calls: ['detect 1', 'acquire 1', `detect ${ZOOM_OUT}`, `acquire ${ZOOM_OUT}`, 'acquire 1'] });
  assert.deepEqual(await run(unsure, null), { pass: 1, confidence: unsure, calls: ['detect 1', 'acquire 1', `detect ${ZOOM_OUT}`, `acquire ${ZOOM_OUT}`, 'acquire 1'] });
  assert.deepEqual(await run(unsure, undefined), { pass: 1, confidence: unsure, calls: ['detect 1', 'acquire 1', `detect ${ZOOM_OUT}`] });
  // nothing from the plain pass
  assert.deepEqual(await run(null, 0.95), { pass: ZOOM_OUT, confidence: 0.95, calls: ['detect 1', 'acquire 1', `detect ${ZOOM_OUT}`, `acquire ${ZOOM_OUT}`] });
  // nothing from either pass: both again on the mirrored frame, then the frame itself back in the tracker
  assert.deepEqual(await run(undefined, null), { pass: 0, confidence: 0,
    calls: ['detect 1', `detect ${ZOOM_OUT}`, `acquire ${ZOOM_OUT}`, 'detect 1', `detect ${ZOOM_OUT}`, `acquire ${ZOOM_OUT}`, 'acquire nothing'] });
});

test('detectAndAcquire with deferRefine (re-acquisition) refines the best detection only when the fits from its unrefined starts fail', async () => {
  const run = async ({ refinable, unrefinedFits }) => {
    const calls = [];
    const det = { score: 0.9, box: [10, 10, 40, 40], upright: [10, 10, 40, 40], roll: 0, refined: false, refinable };
    const detector = {
      detect: async (px, w, h, o) => { calls.push(`detect deferRefine=${o.deferRefine}`); return [det]; },
      refineDetection: async (px, w, h, d) => { calls.push('refine'); assert.equal(d, det); return { ...det, upright: [99, 12, 38, 38], refined: true, refinable: false }; },
    };
    const frame = { face: false };
    const tracker = {
      acquire: (px, w, h, starts) => {
        const refinedFirst = starts[0].upright[0] === 99;
        calls.push(`acquire ${refinedFirst ? 'refined' : 'unrefined'} (${starts.length} starts)`);
        return Object.assign(frame, { face: refinedFirst || unrefinedFits });
      },
    };
    const r = await detectAndAcquire(detector, tracker, new Uint8Array(64 * 64 * 4), 64, 64, { deferRefine: true });
    return { face: r.frame.face, calls };
  };
  const sweeps = acquireStarts([{ score: 0.9, box: [10, 10, 40, 40], upright: [10, 10, 40, 40], roll: 0 }]).length;
  assert.deepEqual(await run({ refinable: true, unrefinedFits: true }), { face: true, calls: ['detect deferRefine=true', 'acquire unrefined (2 starts)'] });
  assert.deepEqual(await run({ refinable: true, unrefinedFits: false }),
    { face: true, calls: ['detect deferRefine=true', 'acquire unrefined (2 starts)', 'refine', `acquire refined (${sweeps - 1} starts)`] });
  // nothing to refine: every start at once, sweeps included
  assert.deepEqual(await run({ refinable: false, unrefinedFits: false }), { face: false, calls: ['detect deferRefine=true', `acquire unrefined (${sweeps} starts)`] });
});

test('rejects bad input', async () => {
  await assert.rejects(detector.detect(new Uint8Array(10), 640, 480), /needs 1228800 bytes/);
  await assert.rejects(detector.detect(new Uint8Array(16), 2, 2, { channels: 2 }), /channels/);
  await assert.rejects(detector.detect(new Uint8Array(16), 0, 2), /bad frame size/);
});

// Its time per frame is measured in `npm run bench` (CNN detect columns, beside MediaPipe's whole frame)
// and by models/detector/time_chromium.mjs for the model card: never asserted on a wall clock here.
