// The `aumotion track` command: JSON contract, several inputs into a folder, exit codes.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, writeFileSync, copyFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT, SKIP_FFMPEG, samplePhoto } from './helpers/fixtures.js';

const CLI = join(ROOT, 'bin', 'aumotion.js');
const run = (...args) => spawnSync(process.execPath, [CLI, ...args], { encoding: 'utf8', maxBuffer: 1 << 26 });

function checkFrame(f) {
  assert.deepEqual(Object.keys(f).sort(), ['aus', 'box', 'confidence', 'face', 'index', 'landmarks', 'pose', 'time'].sort());
  if (!f.face) return;
  assert.equal(f.landmarks.length, 68);
  assert.equal(f.aus.length, 24);
  assert.ok(f.aus.every((v) => v >= 0 && v <= 1));
  assert.ok(f.landmarks.every((p) => p.length === 2 && p.every(Number.isFinite)));
  assert.equal(f.box.length, 4);
  assert.equal(f.pose.quaternion.length, 4);
  assert.equal(f.pose.yawPitchRoll.length, 3);
  assert.equal(f.pose.translation.length, 3);
}

test('usage errors exit 2 with a message', () => {
  const r = run();
  assert.equal(r.status, 2);
  const bad = run('frobnicate');
  assert.equal(bad.status, 2);
  assert.match(bad.stderr, /unknown command/);
});

test('track: images and a video, one JSON per input in a folder; bad inputs exit 1', { skip: SKIP_FFMPEG }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-cli-'));
  try {
    const photo = join(dir, 'group.jpg');
    copyFileSync(samplePhoto(6).path, photo);
    // A short clip from the photo (ffmpeg pans a 640x480 window over it).
    const clip = join(dir, 'pan.mp4');
    const mk = spawnSync('ffmpeg', ['-v', 'error', '-y', '-loop', '1', '-i', photo, '-t', '1', '-r', '10',
      '-vf', 'scale=1280:-2,crop=640:480:200+t*40:500', '-pix_fmt', 'yuv420p', clip]);
    assert.equal(mk.status, 0, String(mk.stderr));
    const out = join(dir, 'out') + '/';
    const r = run('track', photo, clip, '-o', out);
    assert.equal(r.status, 0, r.stderr);
    const img = JSON.parse(readFileSync(join(out, 'group.json'), 'utf8'));
    assert.equal(img.frames.length, 1);
    assert.equal(img.source.width, 1920);
    checkFrame(img.frames[0]);
    const vid = JSON.parse(readFileSync(join(out, 'pan.json'), 'utf8'));
    assert.equal(vid.frames.length, 10);
    assert.equal(vid.source.fps, 10);
    vid.frames.forEach(checkFrame);
    assert.ok(vid.frames.map((f, i) => f.index === i).every(Boolean));
    // Not a video: clear message, exit 1, and the other input is still written.
    const fake = join(dir, 'fake.mp4');
    writeFileSync(fake, 'this is text, not a video');
    const empty = join(dir, 'empty.mp4');
    writeFileSync(empty, '');
    const r2 = run('track', fake, empty, photo, '-o', join(dir, 'out2') + '/');
    assert.equal(r2.status, 1);
    assert.match(r2.stderr, /fake\.mp4: not a readable image or video/);
    assert.match(r2.stderr, /empty\.mp4: the file is empty/);
    assert.ok(JSON.parse(readFileSync(join(dir, 'out2', 'group.json'), 'utf8')).frames.length === 1);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
