// The tracker over a sequence of frames, lost and found: it keeps a face through a clip, drops a
// face that leaves within a few frames and re-acquires one that appears, and its fit confidence is
// what drives the drop; on a sudden jump of the face (a fast head movement, a cut) it re-detects
// instead of drifting.
//   Synthetic (always runs): sample6's face alone on grey (the group photo's other faces masked
//   out), placed through known similarity transforms, so every frame's true landmarks are known.
//   Real clips (../shared, ffmpeg): pyfeat face_noface / noface_face, against the detector alone on
//   each frame (the tracker reset every frame) as the reference for where a face is visible; and
//   the face kept through single_face and three other clips, none reported on no_face.
// (Single frames and the tracker on a synthetic clip with known motion: tracker.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { join } from 'node:path';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { decodeFrames } from '../web/src/node/ffmpegSource.js';
import { SHARED, SKIP_FFMPEG, SKIP_SHARED, applySim, invertSim, nme, samplePhoto, warpFrame } from './helpers/fixtures.js';

const W = 640, H = 480;
const ON_FACE = 0.08; // NME (of the eye-corner distance) below which the landmarks are on the face
const tracker = await createFaceTracker();
const img = samplePhoto(6);
const first = tracker.process(img.data, img.width, img.height);
const SRC = Array.from(first.landmarks), BOX = Array.from(first.box);
const FCX = BOX[0] + BOX[2] / 2, FCY = BOX[1] + BOX[3] / 2;

/** frame -> source similarity: the face centred at (x, y), `size` px wide, turned by `deg` in the image plane. */
function place(x, y, size = 100, deg = 0) {
  const s = BOX[2] / size, t = (deg * Math.PI) / 180, a = s * Math.cos(t), b = s * Math.sin(t);
  return { a, b, tx: FCX - (a * x - b * y), ty: FCY - (b * x + a * y) };
}
const BLANK = null;

/** The frame for a placement: only the face's neighbourhood of the photo, on grey. */
function render(m) {
  if (m === BLANK) return new Uint8Array(W * H * 4).fill(128);
  const dst = warpFrame(img, m, W, H);
  const r = 0.9 * Math.max(BOX[2], BOX[3]);
  for (let y = 0; y < H; y++) {
    for (let x = 0; x < W; x++) {
      const xs = m.a * x - m.b * y + m.tx - FCX, ys = m.b * x + m.a * y + m.ty - FCY;
      if (Math.abs(xs) > r || Math.abs(ys) > 1.15 * r) { const o = (y * W + x) * 4; dst[o] = dst[o + 1] = dst[o + 2] = 128; }
    }
  }
  return dst;
}

function truth(m) {
  const inv = invertSim(m), out = [];
  for (let k = 0; k < 68; k++) out.push(...applySim(inv, SRC[2 * k], SRC[2 * k + 1]));
  return out;
}

/** Runs a sequence of placements; per frame { face, mode, error (NME vs the truth, or null) }. */
function runSequence(seq) {
  tracker.reset();
  return seq.map((m) => {
    const f = tracker.process(render(m), W, H);
    return { face: f.face, mode: f.mode, error: f.face && m !== BLANK ? nme(f.landmarks, truth(m)) : null };
  });
}

const hold = (m, n) => Array(n).fill(m);
const show = (r) => r.map((f) => (f.face ? `${f.mode[0]}${f.error === null ? '?' : (f.error * 100).toFixed(0)}` : '.')).join(' ');

/** Frames from `at` until the landmarks are on the face (0: on the very frame), or Infinity. */
function framesToLock(r, at) {
  for (let i = at; i < r.length; i++) if (r[i].face && r[i].error < ON_FACE) return i - at;
  return Infinity;
}

test('a sudden jump of the face (280, 100, 60 px, and back) is re-detected on the new position, not drifted to', () => {
  const cases = [
    ['280 px', place(180, 240), place(460, 240)],
    ['100 px', place(320, 240), place(420, 240)],
    ['60 px diagonal', place(300, 220), place(345, 260)],
  ];
  for (const [name, a, b] of cases) {
    const r = runSequence([...hold(a, 5), ...hold(b, 5), ...hold(a, 4)]);
    console.log(`# jump ${name}: ${show(r)}`);
    for (const at of [5, 10]) {
      const lag = framesToLock(r, at);
      assert.ok(lag <= 1, `jump ${name} at frame ${at}: on the new face after ${lag} frames (${show(r)})`);
    }
    assert.equal(r[5].mode, 'detected', `jump ${name}: the tracker lets go and re-detects on the jump frame (${show(r)})`);
    // No frame reports a face whose landmarks are elsewhere (stuck at the old place, or drifting).
    r.forEach((f, i) => assert.ok(!f.face || f.error < ON_FACE, `jump ${name}, frame ${i}: a face reported ${(f.error * 100).toFixed(1)} % off (${show(r)})`));
    assert.ok(r.filter((f) => f.mode === 'tracked').length >= 10, 'between the jumps it tracks');
  }
});

test('a fast head turn (35 degrees of roll, or 1.7x closer, in one frame) lands on the face within a frame', () => {
  const cases = [
    ['roll 0 -> 35 deg', place(320, 240), place(320, 240, 100, 35)],
    ['size 100 -> 170 px', place(320, 240), place(320, 240, 170)],
    ['move 220 px and 1.4x closer', place(200, 240), place(420, 260, 140)],
  ];
  for (const [name, a, b] of cases) {
    const r = runSequence([...hold(a, 5), ...hold(b, 5), ...hold(a, 3)]);
    console.log(`# ${name}: ${show(r)}`);
    for (const at of [5, 10]) assert.ok(framesToLock(r, at) <= 1, `${name} at frame ${at}: ${show(r)}`);
    r.forEach((f, i) => assert.ok(!f.face || f.error < ON_FACE, `${name}, frame ${i}: ${show(r)}`));
  }
});

test('face -> no face -> face: dropped on the first empty frame, re-acquired on the first frame with the face', () => {
  const a = place(320, 240), b = place(250, 200, 120);
  const r = runSequence([...hold(a, 6), ...hold(BLANK, 4), ...hold(b, 4), ...hold(BLANK, 1), ...hold(a, 3)]);
  console.log(`# lost and found: ${show(r)}`);
  assert.ok(r.slice(0, 6).every((f) => f.face));
  assert.ok(r.slice(6, 10).every((f) => !f.face), 'no face on the empty frames');
  assert.equal(framesToLock(r, 10), 0, 're-acquired on the first frame with the face');
  assert.equal(r[10].mode, 'detected');
  assert.equal(r[14].face, false, 'a single empty frame is not bridged over');
  assert.equal(framesToLock(r, 15), 0);
});

// ---- real clips ---------------------------------------------------------------------------------

async function compareWithDetector(clip) {
  const reference = await createFaceTracker(); // reset every frame: the detector's answer alone
  const clinging = await createFaceTracker({ options: { keepThreshold: 0 } }); // never lets go on confidence
  tracker.reset();
  const seq = { tracked: [], detector: [], keepAtZero: [] };
  try {
    for await (const f of decodeFrames(join(SHARED, 'videos', clip))) {
      seq.tracked.push(tracker.process(f.data, f.width, f.height, f.time).face);
      reference.reset();
      seq.detector.push(reference.process(f.data, f.width, f.height, f.time).face);
      seq.keepAtZero.push(clinging.process(f.data, f.width, f.height, f.time).face);
    }
  } finally {
    reference.dispose();
    clinging.dispose();
  }
  return seq;
}

const switchAt = (s) => s.findIndex((v, i) => i > 0 && v !== s[i - 1]);
const line = (s) => s.map((v) => (v ? 'F' : '.')).join('');

test('real clips: the face is dropped / re-acquired within 2 frames of where the detector alone sees it go / come; confidence drives the drop', { skip: SKIP_SHARED || SKIP_FFMPEG, timeout: 240_000 }, async () => {
  for (const [clip, startsWithFace] of [['pyfeat_testdata--face_noface.mp4', true], ['pyfeat_testdata--noface_face.mp4', false]]) {
    const { tracked, detector, keepAtZero } = await compareWithDetector(clip);
    const cut = switchAt(detector), got = switchAt(tracked);
    assert.ok(cut > 0, `${clip}: the detector alone sees a switch`);
    const lag = got - cut;
    console.log(`# ${clip}: ${tracked.length} frames; detector alone switches at frame ${cut}, the tracker at ${got} (${lag >= 0 ? '+' : ''}${lag} frames)` +
      (startsWithFace ? `; with keepThreshold 0 the face is still reported ${keepAtZero.slice(cut).filter(Boolean).length} frames after` : ''));
    assert.equal(tracked[0], startsWithFace);
    assert.ok(lag >= 0 && lag <= 2, `${clip}: the tracker switches ${lag} frames after the detector\ntracker  ${line(tracked)}\ndetector ${line(detector)}`);
    // Away from the switch (and the clip's last frame), tracker and detector agree on every frame.
    const disagree = tracked.map((v, i) => (v !== detector[i] && Math.abs(i - cut) > 2 && i < tracked.length - 1 ? i : -1)).filter((i) => i >= 0);
    assert.deepEqual(disagree, [], `${clip}: frames where tracker and detector disagree`);
    if (startsWithFace) {
      // The drop is the fit's confidence: a tracker that never lets go on confidence clings to the
      // empty frames (drifts) long after the face has gone.
      assert.ok(keepAtZero.slice(cut + 3).filter(Boolean).length >= 10, `keepThreshold 0: ${line(keepAtZero)}`);
    }
  }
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
