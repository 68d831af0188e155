// Accuracy floors on the development data (../shared/data): the landmarks on the 300-W validation
// faces. Skips with a message in a fresh clone, where ../shared is absent. (The real clips from
// ../shared, where the tracker keeps, drops and re-acquires the face: tracker-tracking.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import jpeg from 'jpeg-js';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { SHARED, SKIP_SHARED, nme } from './helpers/fixtures.js';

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
