// Accuracy floors on the development data (../shared/data): the landmarks on the 300-W validation
// faces. Skips with a message in a fresh clone, where ../shared is absent. (The real clips from
// ../shared, where the tracker keeps, drops and re-acquires the face: tracker-tracking.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import jpeg from 'jpeg-js';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { createAumotion } from '../web/src/pipeline.js';
import { SHARED, SKIP_SHARED, nme, warpFrame } from './helpers/fixtures.js';
import { darken, tightCrop } from './helpers/faceImages.js';

function readPts(path) {
  const lines = readFileSync(path, 'utf8').split('\n');
  const start = lines.findIndex((l) => l.trim() === '{') + 1;
  return Float32Array.from(lines.slice(start, start + 68).flatMap((l) => l.trim().split(/\s+/).map((v) => Number(v) - 1)));
}

function bbox(lm) {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (let i = 0; i < 68; i++) {
    x0 = Math.min(x0, lm[2 * i]); x1 = Math.max(x1, lm[2 * i]);
    y0 = Math.min(y0, lm[2 * i + 1]); y1 = Math.max(y1, lm[2 * i + 1]);
  }
  return [x0, y0, x1 - x0, y1 - y0];
}

test('300-W validation landmarks: NME floors from the landmark box and from our detector', { skip: SKIP_SHARED }, async () => {
  const dir = join(SHARED, 'landmarks', 'val');
  const tracker = await createFaceTracker();
  const fromBox = [], fromDetector = [];
  for (const name of readdirSync(dir).filter((f) => f.endsWith('.pts')).sort()) {
    const gt = readPts(join(dir, name));
    const img = jpeg.decode(readFileSync(join(dir, name.replace('.pts', '.jpg'))), { useTArray: true, formatAsRGBA: true });
    fromBox.push(nme(tracker.fitBox(img.data, img.width, img.height, bbox(gt), { prior: 'landmarks' }).landmarks, gt));
    tracker.reset();
    const f = tracker.process(img.data, img.width, img.height);
    fromDetector.push(f.face ? nme(f.landmarks, gt) : Infinity);
  }
  const stats = (e) => {
    const found = e.filter(Number.isFinite);
    return { mean: found.reduce((s, v) => s + v, 0) / found.length, fail: e.filter((v) => v > 0.1).length / e.length, found: found.length / e.length };
  };
  const box = stats(fromBox), det = stats(fromDetector);
  console.log(`val NME from landmark box: ${(box.mean * 100).toFixed(2)}% (failures >10%: ${(box.fail * 100).toFixed(1)}%); ` +
    `from detector: ${(det.mean * 100).toFixed(2)}% on ${(det.found * 100).toFixed(1)}% found (failures incl. missed: ${(det.fail * 100).toFixed(1)}%)`);
  assert.ok(box.mean <= 0.045, `NME from landmark box ${box.mean}`);
  assert.ok(box.fail <= 0.07, `failure rate ${box.fail}`);
  assert.ok(det.mean <= 0.045 && det.found >= 0.95, `detector path: NME ${det.mean}, found ${det.found}`);
});

/** `img` rolled by `deg` about its centre into a square canvas that holds all of it, and `gt` with it. */
function rolled(img, gt, deg) {
  const side = Math.ceil(Math.max(img.width, img.height) * 1.42), c = Math.cos((deg * Math.PI) / 180), s = Math.sin((deg * Math.PI) / 180);
  const ci = [img.width / 2, img.height / 2], co = side / 2;
  // warpFrame takes canvas -> photo: the inverse rotation about the two centres
  const sim = { a: c, b: -s, tx: ci[0] - (c * co + s * co), ty: ci[1] - (-s * co + c * co) };
  const pts = gt.map((v, i) => (i % 2
    ? co + s * (gt[i - 1] - ci[0]) + c * (v - ci[1])
    : co + c * (v - ci[0]) - s * (gt[i + 1] - ci[1])));
  return [{ width: side, height: side, data: warpFrame(img, sim, side, side) }, pts];
}

test('300-W validation faces through the pipeline\'s path (face detector, then acquire): as photographed, cropped tight, dark, rolled', { skip: SKIP_SHARED }, async (t) => {
  // What a dropped photo or a webcam's first frame gets: process() on an untracked frame runs the
  // CNN face detector, then FaceTracker::acquire (its starts, two refits each, the confidence gate).
  const dir = join(SHARED, 'landmarks', 'val');
  const aumotion = await createAumotion({ au: false });
  const errors = { photo: [], tight: [], dark: [], rolled: [] };
  const fit = async (img, gt) => {
    aumotion.reset();
    const f = await aumotion.process(img.data, img.width, img.height, 0);
    return f.face ? nme(f.landmarks, gt) : Infinity;
  };
  const names = readdirSync(dir).filter((f) => f.endsWith('.pts')).sort();
  for (const [k, name] of names.entries()) {
    const gt = readPts(join(dir, name));
    const img = jpeg.decode(readFileSync(join(dir, name.replace('.pts', '.jpg'))), { useTArray: true, formatAsRGBA: true });
    const tight = tightCrop(img, bbox(gt));
    errors.photo.push(await fit(img, gt));
    errors.tight.push(await fit(tight, gt.map((v, i) => v - (i % 2 ? tight.y : tight.x))));
    errors.dark.push(await fit(darken(img, k + 1), gt));
    errors.rolled.push(await fit(...rolled(img, gt, [30, -30, 45, -45][k % 4])));
  }
  await aumotion.dispose();
  const summary = {};
  for (const [view, e] of Object.entries(errors)) {
    const found = e.filter(Number.isFinite);
    summary[view] = { found: found.length / e.length, nme: found.reduce((s, v) => s + v, 0) / found.length };
    t.diagnostic(`${view}: found ${found.length}/${e.length}, mean NME ${(100 * summary[view].nme).toFixed(2)}% ` +
      `(a miss counted as 10 %: ${(100 * e.reduce((s, v) => s + (Number.isFinite(v) ? v : 0.1), 0) / e.length).toFixed(2)}%)`);
  }
  // Measured: photo 223/224 at 3.46 %, tight 224 at 3.58 %, dark 222 at 4.51 %, rolled 223 at 3.58 %; before the
  // last try on the mirrored frame (pipeline.js _mirroredAcquire) rolled 216 at 3.53 %, the rest the same; before the
  // zoomed-out detector pass (faceDetector.js ZOOM_OUT, tried when the plain one acquires nothing): 223, 222,
  // 217, 213 (acquire threshold 0.92; at 0.99: 222, 222, 217, 212); before the SDM's stages were trained on
  // the CNN detector's starts: 222 at 3.55 %, 221 at 3.53 %, 214 at 4.59 %, 207 at 3.61 %.
  assert.ok(summary.photo.found >= 0.98 && summary.photo.nme <= 0.037, `photos: ${JSON.stringify(summary.photo)}`);
  assert.ok(summary.tight.found >= 0.995 && summary.tight.nme <= 0.038, `tight crops: ${JSON.stringify(summary.tight)}`);
  assert.ok(summary.dark.found >= 0.98 && summary.dark.nme <= 0.047, `dark copies: ${JSON.stringify(summary.dark)}`);
  assert.ok(summary.rolled.found >= 0.99 && summary.rolled.nme <= 0.037, `rolled copies: ${JSON.stringify(summary.rolled)}`);
});
