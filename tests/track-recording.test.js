// A recording (a processed video or a live take) kept compact, and its gap-filled playback: what a
// 30-minute take at 30 frames/s costs in memory, the take's cap, times from the first frame, and the
// take surviving a face lost mid-take (the same gap rule as videos).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { MAX_TAKE_FRAMES, TrackRecording } from '../web/src/trackRecording.js';
import { RecordedTake } from '../web/src/recordedTake.js';
import { createFrame } from '../web/src/aumotionFrame.js';
import { GAP_EASE_MS, GAP_HOLD_MS } from '../web/src/faceGaps.js';

/** A camera frame at `timeMs` with a face (AUs 0.5, a 20° yaw) or without. */
function cameraFrame(f, timeMs, face) {
  f.time = timeMs;
  f.face = face;
  f.confidence = face ? 0.9 : 0;
  f.landmarks.fill(100);
  f.pose.ok = face;
  f.pose.quaternion.set([0, Math.sin(Math.PI / 18), 0, Math.cos(Math.PI / 18)]);
  f.aus = face ? (f._aus ??= new Float32Array(24).fill(0.5)) : null;
  return f;
}

test('a 30-minute live take at 30 frames/s stays bounded (under 48 MB), and the take stops at its cap', () => {
  const frames = 30 * 60 * 30;
  const rec = new TrackRecording({ file: 'camera take', width: 640, height: 480, fps: 30 }, { maxFrames: MAX_TAKE_FRAMES });
  const f = createFrame();
  const t0 = 123456.789; // camera timestamps are on the page's clock
  global.gc?.();
  const before = process.memoryUsage().arrayBuffers;
  for (let i = 0; i < frames; i++) assert.ok(rec.push(cameraFrame(f, t0 + (i * 1000) / 30, i % 100 < 95), t0 + (i * 1000) / 30 - t0) || assert.fail(`frame ${i} refused`));
  const grown = (process.memoryUsage().arrayBuffers - before) / 2 ** 20;
  assert.equal(rec.length, frames);
  const mb = rec.byteLength / 2 ** 20;
  console.log(`# 30 min at 30 fps: ${frames} frames, ${mb.toFixed(1)} MB of rows, array buffers grew ${grown.toFixed(1)} MB`);
  assert.ok(mb < 48, `${mb.toFixed(1)} MB for a 30-minute take`);
  assert.ok(grown < 96, `array buffers grew ${grown.toFixed(1)} MB (rows double as they fill: at most twice the rows)`);
  assert.ok(Math.abs(rec.timeAt(frames - 1) - ((frames - 1) * 1000) / 30) < 1e-6, 'times kept in ms from the first frame, exactly (float64)');
  assert.equal(rec.frame(0).time, 0);
  // The cap: a small one stands in for MAX_TAKE_FRAMES (an hour at 30 fps).
  assert.equal(MAX_TAKE_FRAMES, 30 * 60 * 60);
  const capped = new TrackRecording({ width: 1, height: 1, fps: 30 }, { maxFrames: 3 });
  assert.deepEqual([0, 1, 2, 3, 4].map((i) => capped.push(cameraFrame(f, i * 33, true))), [true, true, true, false, false]);
  assert.equal(capped.length, 3);
});

test('a take survives a face lost mid-take: the same hold-then-ease as a video, then the face comes back', () => {
  const fps = 30, n = 90, lost = [30, 60]; // frames 30..59 without a face (1 s)
  const rec = new TrackRecording({ file: 'camera take', width: 640, height: 480, fps });
  const f = createFrame();
  for (let i = 0; i < n; i++) rec.push(cameraFrame(f, (i * 1000) / fps, i < lost[0] || i >= lost[1]));
  const take = new RecordedTake(rec.result(3));
  assert.equal(take.frames, n);
  assert.ok(take.hasFace);
  const at = (ms) => take.poseAt(lost[0] - 1 + Math.round((ms / 1000) * fps));
  assert.ok(Math.abs(at(GAP_HOLD_MS - 20).aus[0] - 0.5) < 1e-6, 'held');
  assert.ok(Math.abs(at(GAP_HOLD_MS + GAP_EASE_MS / 2).aus[0] - 0.25) < 0.02, 'easing');
  assert.equal(at(GAP_HOLD_MS + GAP_EASE_MS + 50).aus[0], 0, 'neutral');
  assert.equal(take.poseAt(lost[1]).aus[0], 0.5, 'the face is back');
  assert.equal(take.frameAt(1000), 30);
  // The files of the take: one JSON frame per camera frame, the lost ones without a face.
  const doc = JSON.parse([...rec.jsonChunks()].join(''));
  assert.equal(doc.frames.length, n);
  assert.deepEqual(doc.frames.map((x) => x.face).lastIndexOf(false), lost[1] - 1);
  assert.equal(doc.frames[1].time, 0.0333);
});
