// Accuracy floors on the development data (../shared/data): 300-W validation faces and real clips.
// Skips with a message in a fresh clone, where ../shared is absent.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import jpeg from 'jpeg-js';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { decodeFrames } from '../web/src/node/ffmpegSource.js';
import { SHARED, SKIP_SHARED, SKIP_FFMPEG, nme } from './helpers/fixtures.js';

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

async function faceSequence(tracker, clip) {
  tracker.reset();
  const seq = [];
  for await (const f of decodeFrames(join(SHARED, 'videos', clip))) seq.push(tracker.process(f.data, f.width, f.height, f.time).face);
  return seq;
}

const skipVideos = SKIP_SHARED || SKIP_FFMPEG;

test('real clips: keeps the face, recovers after face<->no-face, reports no face on no_face', { skip: skipVideos }, async () => {
  const tracker = await createFaceTracker();
  const count = (s) => s.filter(Boolean).length;
  const single = await faceSequence(tracker, 'pyfeat_testdata--single_face.mp4');
  assert.ok(count(single) >= single.length * 0.97, `single_face: face in ${count(single)}/${single.length}`);
  const none = await faceSequence(tracker, 'pyfeat_testdata--no_face.mp4');
  assert.equal(count(none), 0, 'no_face: no frame reports a face');
  // face_noface: a face, then none; noface_face: none, then a face. Each switch happens once,
  // within a few frames, with no flicker on either side.
  for (const [clip, startsWithFace] of [['pyfeat_testdata--face_noface.mp4', true], ['pyfeat_testdata--noface_face.mp4', false]]) {
    const s = await faceSequence(tracker, clip);
    let switches = 0;
    for (let i = 1; i < s.length; i++) if (s[i] !== s[i - 1]) switches++;
    assert.equal(s[0], startsWithFace, `${clip}: first frame`);
    assert.ok(switches >= 1 && switches <= 3, `${clip}: ${switches} face/no-face switches`);
    assert.ok(count(s) > 30 && count(s) < s.length - 30, `${clip}: face in ${count(s)}/${s.length}`);
  }
  for (const clip of ['liveportrait_driving--d0.mp4', 'spectre_mead--M003_level_1_happy_024.mp4', 'videoretalking_face--1.mp4']) {
    const s = await faceSequence(tracker, clip);
    assert.ok(count(s) >= s.length * 0.95, `${clip}: face in ${count(s)}/${s.length}`);
  }
});
