// The `aumotion track` command: JSON contract, several inputs into a folder, exit codes.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { copyFileSync, mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT, SKIP_FFMPEG, samplePhoto, writeFaceClip } from './helpers/fixtures.js';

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
  assert.match(bad.stderr, /unknown command.* \[BAD_ARGUMENT\]$/m);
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
    assert.match(r2.stderr, /fake\.mp4: not a readable image or video.* \[NOT_MEDIA\]$/m);
    assert.match(r2.stderr, /empty\.mp4: the file is empty \[EMPTY\]$/m);
    assert.ok(JSON.parse(readFileSync(join(dir, 'out2', 'group.json'), 'utf8')).frames.length === 1);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

/** A 640x480 clip of a face from a sample photo, moving and turning a little (frames `gap` have no face). */
const faceClip = (path, { n = 12, fps = 10, x = 350, gap = [] } = {}) => writeFaceClip(path, { n, fps, x, gap });

test('track: a folder, in parallel (--jobs 2) gives the same files as one job; --csv beside the JSON', { skip: SKIP_FFMPEG }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-cli-jobs-'));
  try {
    const input = join(dir, 'in');
    mkdirSync(input);
    const photo = join(input, 'b-group.jpg');
    copyFileSync(samplePhoto(6).path, photo);
    faceClip(join(input, 'a-pan.mp4'), { n: 8, gap: [4, 5] });
    faceClip(join(input, 'c-pan.mp4'), { n: 8, x: 330 });
    writeFileSync(join(input, 'notes.txt'), 'not media: ignored');
    mkdirSync(join(input, 'sub.mp4')); // a folder inside: not recursed into
    const outs = {};
    for (const jobs of ['1', '2']) {
      const out = join(dir, `out${jobs}`) + '/';
      const r = run('track', input, '-o', out, '--jobs', jobs, '--csv');
      assert.equal(r.status, 0, r.stderr);
      assert.equal(r.stderr, '', 'no progress output without a TTY');
      outs[jobs] = Object.fromEntries(readdirSync(out).sort().map((f) => [f, readFileSync(join(out, f), 'utf8')]));
    }
    assert.deepEqual(Object.keys(outs['1']), ['a-pan.csv', 'a-pan.json', 'b-group.csv', 'b-group.json', 'c-pan.csv', 'c-pan.json']);
    for (const f of Object.keys(outs['1'])) assert.equal(outs['2'][f], outs['1'][f], `${f}: --jobs 2 differs from --jobs 1`);
    const doc = JSON.parse(outs['1']['a-pan.json']);
    assert.equal(doc.frames.length, 8);
    assert.ok(doc.summary.framesWithFace >= 4, `${doc.summary.framesWithFace} frames with a face`);
    const csv = outs['1']['a-pan.csv'].trim().split('\n');
    assert.equal(csv.length, 1 + 8);
    assert.match(csv[0], /^index,time_s,face,eyeBlinkLeft,.*,noseSneer,yaw,pitch,roll$/);
    // Single file: -o x.json --csv writes x.csv; --csv without -o and a folder without -o DIR are usage errors.
    const r = run('track', photo, '-o', join(dir, 'one.json'), '--csv');
    assert.equal(r.status, 0, r.stderr);
    assert.equal(readFileSync(join(dir, 'one.csv'), 'utf8').split('\n')[0].split(',').length, 30);
    assert.equal(run('track', photo, '--csv').status, 2);
    assert.equal(run('track', input).status, 2);
    assert.equal(run('track', input, '-o', join(dir, 'x'), '--jobs', '0').status, 2);
    // An empty folder is a failed input (exit 1); the other inputs are still written.
    mkdirSync(join(dir, 'empty'));
    const r2 = run('track', join(dir, 'empty'), photo, '-o', join(dir, 'out3') + '/', '--jobs', '2');
    assert.equal(r2.status, 1);
    assert.match(r2.stderr, /empty: no images or videos in this folder \[EMPTY\]$/m);
    assert.ok(readFileSync(join(dir, 'out3', 'b-group.json'), 'utf8').length > 0);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('export and bench: --help, usage errors', () => {
  for (const cmd of ['track', 'export', 'bench']) {
    const r = run(cmd, '--help');
    assert.equal(r.status, 0);
    assert.match(r.stdout, new RegExp(`^usage: aumotion ${cmd} `));
  }
  assert.equal(run('bench', 'a.mp4', 'b.mp4').status, 2);
  assert.equal(run('track', 'x.jpg', '--frobnicate').status, 2);
});

test('bench: frames/s and x real time, --json', { skip: SKIP_FFMPEG }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-bench-'));
  try {
    const clip = join(dir, 'face.mp4');
    faceClip(clip, { n: 10 });
    const r = run('bench', clip, '--json');
    assert.equal(r.status, 0, r.stderr);
    const j = JSON.parse(r.stdout);
    assert.equal(j.width, 640);
    assert.equal(j.height, 480);
    assert.equal(j.frames, 10);
    assert.ok(j.framesWithFace >= 1);
    assert.ok(j.fps > 0 && Math.abs(j.realtime - j.fps / 10) < 0.01);
    const table = run('bench', clip);
    assert.equal(table.status, 0, table.stderr);
    assert.match(table.stdout, /frames\/s\s+\d/);
    assert.match(table.stdout, /x real time\s+\d/);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
