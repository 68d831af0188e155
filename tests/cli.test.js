// The command line (bin/aumotion.js): `aumotion track`'s JSON contract, several inputs into a
// folder, in parallel, CSV; `bench`; --help and usage errors (exit 2). Bad inputs exit 1 with one
// line each (the file and the reason) and leave the other inputs written:
//   track: zero-byte, text named .mp4, truncated MP4 (index missing; data cut; cut late), audio
//   only, a missing file, MPEG-4 Part 2 (ffmpeg decodes it: written), no face (testsrc: written,
//   with a note), a 1x1 image, an empty folder;
//   export: a not-glTF, a folder, a no-morph-target, a truncated, an over-size and a missing avatar,
//   a video without a face, a text file as the video.
// Media files are made with ffmpeg from a sample photo (no ../shared needed). (The exporter and
// more of `aumotion export`: export.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { copyFileSync, existsSync, mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT, SKIP_FFMPEG, cutFile, ffmpeg, samplePhoto, writeFaceClip } from './helpers/fixtures.js';
import { writeTestAvatars } from './helpers/gltf.js';
import { MAX_AVATAR_BYTES } from '../web/src/avatarBinding.js';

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

test('track without ffmpeg installed: exit 1, one line naming the missing tool [NO_FFMPEG]', { skip: SKIP_FFMPEG }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-noffmpeg-'));
  try {
    const img = join(dir, 'face.png');
    ffmpeg(['-f', 'lavfi', '-i', 'color=c=gray:s=64x48', '-frames:v', '1', img]);
    const r = spawnSync(process.execPath, [CLI, 'track', img, '-o', join(dir, 'out.json')], { encoding: 'utf8', env: { ...process.env, PATH: join(dir, 'empty') } });
    assert.equal(r.status, 1, r.stderr);
    assert.match(r.stderr, /ffmpeg and ffprobe are needed to decode media: install ffmpeg .*\[NO_FFMPEG\]/);
    assert.equal(existsSync(join(dir, 'out.json')), false);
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

// ---- bad inputs: one line each, the other inputs still written -----------------------------------

/** The stderr lines of a run, each checked to be one line naming `file`. */
function lineFor(stderr, file) {
  const lines = stderr.trim().split('\n').filter((l) => l.includes(file));
  assert.equal(lines.length, 1, `one line for ${file}:\n${stderr}`);
  return lines[0];
}

test('CLI track: bad inputs exit 1 with one line each (file and reason); the other inputs are still written', { skip: SKIP_FFMPEG, timeout: 240_000 }, () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-cli-bad-track-'));
  try {
    const p = (name) => join(dir, name);
    writeFaceClip(p('face.mp4'), { n: 10 });
    writeFaceClip(p('face-faststart.mp4'), { n: 10, faststart: true });
    writeFileSync(p('empty.mp4'), '');
    writeFileSync(p('text.mp4'), 'this is a text file named like a video\n');
    cutFile(p('face.mp4'), p('cut-index.mp4'), 0.3); // moov atom at the end: cut off
    cutFile(p('face-faststart.mp4'), p('cut-data.mp4'), 0.3); // moov first: the frames are cut off
    ffmpeg(['-f', 'lavfi', '-i', 'sine=frequency=440:duration=1', p('audio.mp4')]);
    ffmpeg(['-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=10:duration=1', '-pix_fmt', 'yuv420p', p('noface.mp4')]);
    ffmpeg(['-i', p('face.mp4'), '-c:v', 'mpeg4', '-q:v', '3', p('mpeg4.mp4')]); // MPEG-4 Part 2: browsers refuse it, ffmpeg decodes it
    ffmpeg(['-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', '1x1', '-i', 'pipe:0', '-frames:v', '1', p('one.png')], Buffer.alloc(4, 128));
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
    writeFaceClip(p('long.mp4'), { n: 40, faststart: true });
    cutFile(p('long.mp4'), p('cut-late.mp4'), 0.85);
    const late = run('track', p('cut-late.mp4'), '-o', p('late.json'));
    assert.equal(late.status, 1);
    assert.match(late.stderr, /cut-late\.mp4: the video is truncated \(the file ends early\): only \d+ of its 40 frames could be decoded \[TRUNCATED\]$/m);
    assert.ok(!existsSync(p('late.json')));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('CLI export: a bad avatar or a video without a face exits 1 with one line, nothing written; a good export afterwards works', { skip: SKIP_FFMPEG, timeout: 240_000 }, async () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-cli-bad-export-'));
  try {
    const p = (name) => join(dir, name);
    writeFaceClip(p('face.mp4'), { n: 6 });
    ffmpeg(['-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=10:duration=1', '-pix_fmt', 'yuv420p', p('noface.mp4')]);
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
