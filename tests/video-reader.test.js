// The CLI's video reader (web/src/node/ffmpegSource.js openVideo + videoReaderWorker.js): ffprobe and
// ffmpeg on a reader thread that fills a ring of frame slots while the caller tracks. Every frame must
// arrive, in order and byte for byte, however fast or slow the caller is; a caller that stops early
// stops ffmpeg; a one-pixel image (decoded before its probe returns) is never lost.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { createHash } from 'node:crypto';
import { existsSync, mkdtempSync, readFileSync, readdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { SKIP_FFMPEG, ffmpeg } from './helpers/fixtures.js';
import { decodeFrames, openVideo } from '../web/src/node/ffmpegSource.js';

const md5 = (bytes) => createHash('md5').update(bytes).digest('hex');

/** The frames' hashes as ffmpeg itself writes them (one run, no pipe games). */
function reference(path, width, height) {
  const raw = spawnSync('ffmpeg', ['-v', 'error', '-nostdin', '-i', path, '-map', '0:v:0', '-vsync', 'passthrough', '-f', 'rawvideo', '-pix_fmt', 'rgba', 'pipe:1'], { maxBuffer: 1 << 28 }).stdout;
  const n = width * height * 4;
  return Array.from({ length: raw.length / n }, (_, i) => md5(raw.subarray(i * n, (i + 1) * n)));
}

/** Processes whose command line names `path` (Linux /proc), e.g. an ffmpeg still decoding it. */
function processesOn(path) {
  return readdirSync('/proc').filter((d) => /^\d+$/.test(d)).filter((d) => {
    try { return readFileSync(`/proc/${d}/cmdline`, 'utf8').includes(path); } catch { return false; }
  });
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
const busy = (ms) => { for (const end = performance.now() + ms; performance.now() < end;); };

test('every frame arrives in order, byte for byte, for a fast, a slow and a blocking caller', { skip: SKIP_FFMPEG }, async () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-reader-'));
  try {
    const clip = join(dir, 'clip.mp4');
    // 60 frames of 320x240 (300 KB each, several pipe chunks), more than the ring holds
    ffmpeg(['-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=25:duration=2.4', '-pix_fmt', 'yuv420p', clip]);
    const want = reference(clip, 320, 240);
    assert.equal(want.length, 60);
    for (const pace of [() => {}, () => busy(4), () => sleep(3)]) {
      const got = [];
      for await (const f of decodeFrames(clip)) {
        assert.equal(f.index, got.length);
        assert.equal(f.time, f.index * 40);
        got.push(md5(f.data));
        await pace();
      }
      assert.deepEqual(got, want);
    }
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('a one-pixel image gives its frame every time; an early stop ends ffmpeg; info says the size', { skip: SKIP_FFMPEG }, async () => {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-reader-'));
  try {
    const png = join(dir, 'one.png');
    ffmpeg(['-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', '1x1', '-i', 'pipe:0', '-frames:v', '1', png], Buffer.from([10, 20, 30, 255]));
    for (let i = 0; i < 12; i++) {
      const frames = [];
      for await (const f of decodeFrames(png)) frames.push(Array.from(f.data));
      assert.deepEqual(frames, [[10, 20, 30, 255]], `run ${i}`);
    }
    const clip = join(dir, 'long.mp4');
    ffmpeg(['-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=25:duration=20', '-pix_fmt', 'yuv420p', clip]);
    const opened = openVideo(clip);
    assert.deepEqual(await opened.info, { width: 320, height: 240, fps: 25, frames: 500, codec: 'h264', isImage: false });
    let n = 0;
    for await (const f of opened.frames) if (++n === 3) break; // the reader thread and ffmpeg stop
    assert.equal(n, 3);
    if (existsSync('/proc/self/cmdline')) assert.deepEqual(processesOn(clip), [], 'ffmpeg stopped with the reader');
    const unread = openVideo(clip); // opened, never read: close() stops it
    await unread.info;
    await unread.frames.close();
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test('a missing or empty file rejects info and the frames with its coded error', { skip: SKIP_FFMPEG }, async () => {
  const opened = openVideo('/no/such/file.mp4');
  await assert.rejects(opened.info, { code: 'NOT_FOUND' });
  await assert.rejects(async () => { for await (const f of opened.frames) void f; }, { code: 'NOT_FOUND' });
});
