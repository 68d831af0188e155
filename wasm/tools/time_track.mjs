#!/usr/bin/env node
// A/B timing of core builds on tracked frames: each build's FaceTracker.process() over the same frames
// of a clip, the builds alternated round by round in one process, so a change of machine load hits both.
// Per build: the median tracked-frame time of each round, and the best (lowest) of those medians, which is
// the figure least disturbed by the other jobs on shared cores. Not a test (no wall-clock asserts): a tool
// for speed work on the core, beside `npm run bench`, which measures the shipped build in Chromium.
//
//   node wasm/tools/time_track.mjs OLD_DIST wasm/dist [--clip FILE] [--rounds 8]
//
// Each build is a directory holding a build's aumotion_core.js and aumotion_core.wasm (emscripten's .js
// and .wasm only work as a pair), e.g. an older one: mkdir /tmp/old && for f in js wasm; do
// git show REV:wasm/dist/aumotion_core.$f > /tmp/old/aumotion_core.$f; done
//
// Needs ffmpeg (decodes the clip to 640x480 RGBA, letterboxed) and, by default, ../shared's
// liveportrait_driving--d0.mp4.
import { readFileSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { join } from 'node:path';
import { parseArgs } from 'node:util';
import { pathToFileURL } from 'node:url';
import { createFaceTrackerOn } from '../../web/src/faceTracker.js';

const ROOT = new URL('../..', import.meta.url).pathname;
const W = 640, H = 480;
const { values: opts, positionals: builds } = parseArgs({
  allowPositionals: true,
  options: { clip: { type: 'string', default: join(ROOT, '..', 'shared', 'data', 'videos', 'liveportrait_driving--d0.mp4') }, rounds: { type: 'string', default: '8' } },
});
if (!builds.length) {
  console.error('usage: node wasm/tools/time_track.mjs DIST_A [DIST_B ...] [--clip FILE] [--rounds N]');
  process.exit(2);
}
const dec = spawnSync('ffmpeg', ['-loglevel', 'error', '-i', opts.clip, '-vf', `scale=${W}:${H}:force_original_aspect_ratio=decrease,pad=${W}:${H}:(ow-iw)/2:(oh-ih)/2`,
  '-pix_fmt', 'rgba', '-f', 'rawvideo', '-'], { maxBuffer: 1 << 30 });
if (dec.status !== 0) {
  console.error(`cannot decode ${opts.clip} with ffmpeg: ${dec.error?.message ?? dec.stderr}`);
  process.exit(1);
}
const bytes = dec.stdout, frameBytes = W * H * 4, count = Math.floor(bytes.length / frameBytes);
const frame = (i) => new Uint8Array(bytes.buffer, bytes.byteOffset + i * frameBytes, frameBytes);
const trackers = [];
for (const dir of builds) {
  const { default: createCore } = await import(pathToFileURL(join(dir, 'aumotion_core.js')).href);
  trackers.push(await createFaceTrackerOn(createCore({ wasmBinary: new Uint8Array(readFileSync(join(dir, 'aumotion_core.wasm'))) })));
}

const medians = builds.map(() => []);
for (let round = 0; round < Number(opts.rounds); round++) {
  trackers.forEach((t, k) => {
    t.reset();
    const times = [];
    // Two passes: the first warms the build and acquires the face; only the second's tracked frames count.
    for (let pass = 0; pass < 2; pass++) {
      for (let i = 0; i < count; i++) {
        const a = performance.now();
        const f = t.process(frame(i), W, H, i * 40);
        const b = performance.now();
        if (pass === 1 && f.mode === 'tracked') times.push(b - a);
      }
    }
    times.sort((x, y) => x - y);
    medians[k].push(times.length ? times[times.length >> 1] : NaN);
  });
}
console.log(`${opts.clip}: ${count} frames, ${opts.rounds} rounds, builds alternated`);
builds.forEach((path, k) => {
  const m = medians[k];
  console.log(`${path}: tracked frame median per round ${m.map((v) => v.toFixed(2)).join(' ')} ms; best ${Math.min(...m).toFixed(3)} ms`);
});
for (const t of trackers) t.dispose();
