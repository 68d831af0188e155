#!/usr/bin/env node
// The batch path against MediaPipe's native build (issue 15): the whole process of
// `aumotion track <clip> -o out.json --jobs 1` (Node start, WASM and models, ffmpeg decode, every
// frame, the JSON written) against tests/bench/mediapipe_video.py on the same clip (Python start,
// mediapipe import, model load, OpenCV decode, VIDEO mode with blendshapes). Alternating runs,
// median of `reps` each. npm run bench includes it; alone:
//
//   node tests/bench/cli_vs_mediapipe.mjs [clip.mp4 ...] [--reps 3]
import { spawnSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { basename, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { ROOT } from '../helpers/fixtures.js';
import { decodeArgs } from '../../web/src/node/ffmpegSource.js';
import { stats } from './stages.js';

/** The version of the python3 mediapipe the comparison runs (it needs opencv too), or null without them. */
export function pythonMediapipeVersion() {
  const r = spawnSync('python3', ['-c', 'import cv2, mediapipe; print(mediapipe.__version__)'], { encoding: 'utf8' });
  return r.status === 0 ? r.stdout.trim() : null;
}

/** Why the comparison cannot run here (python3 with mediapipe and opencv), or null. */
export function cliBenchMissing() {
  return pythonMediapipeVersion() ? null : 'needs python3 with mediapipe and opencv-python (pip install mediapipe==1.2.2 opencv-python-headless)';
}

function timed(cmd, argv) {
  const t0 = performance.now();
  const r = spawnSync(cmd, argv, { cwd: ROOT, encoding: 'utf8', maxBuffer: 1 << 26 });
  const ms = performance.now() - t0;
  if (r.status !== 0) throw new Error(`${cmd} ${argv.join(' ')}: ${r.stderr}`);
  return { ms, out: r.stdout };
}

/**
 * @returns {{ clip: string, frames: number, ours: number, mediapipe: number, decode: number }[]} whole-process
 *   ms, medians; the first row is the start-up alone: the first clip's first frame as a one-frame video.
 *   `decode`: the CLI's ffmpeg decode alone (same arguments, its RGBA thrown away), whole process
 */
export function measureCliVsMediapipe(clips, { reps = 3 } = {}) {
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-cli-bench-'));
  try {
    const one = join(dir, 'one-frame.mp4');
    const cut = spawnSync('ffmpeg', ['-v', 'error', '-y', '-i', clips[0], '-frames:v', '1', '-c:v', 'libx264', '-pix_fmt', 'yuv420p', one]);
    if (cut.status !== 0) throw new Error(`ffmpeg: ${cut.stderr}`);
    return [one, ...clips].map((clip) => {
      const ours = [], theirs = [], decode = [];
      let frames = 0;
      for (let i = 0; i < reps; i++) {
        const t0 = performance.now();
        if (spawnSync('ffmpeg', decodeArgs(clip), { stdio: ['ignore', 'ignore', 'ignore'] }).status !== 0) throw new Error(`ffmpeg cannot decode ${clip}`);
        decode.push(performance.now() - t0);
        ours.push(timed(process.execPath, ['bin/aumotion.js', 'track', clip, '-o', join(dir, 'out.json'), '--jobs', '1']).ms);
        const mp = timed('python3', ['tests/bench/mediapipe_video.py', clip]);
        theirs.push(mp.ms);
        frames = JSON.parse(mp.out).frames;
      }
      return { clip: clip === one ? `start-up: one frame of ${basename(clips[0])}` : basename(clip), frames, ours: stats(ours).median, mediapipe: stats(theirs).median, decode: stats(decode).median, startup: clip === one };
    });
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

/** Markdown rows and the all-clips ratio (summed times of the clips, the start-up row aside). */
export function cliTable(rows) {
  const L = ['| clip | frames | `aumotion track`, whole process ms | MediaPipe native (Python) ms | ours/MediaPipe | ffmpeg decode alone ms |', '|---|---|---|---|---|---|'];
  for (const r of rows) L.push(`| ${r.clip} | ${r.frames} | ${r.ours.toFixed(0)} | ${r.mediapipe.toFixed(0)} | ${(r.ours / r.mediapipe).toFixed(2)}× | ${r.decode.toFixed(0)} |`);
  const clips = rows.filter((r) => !r.startup);
  const sum = (k) => clips.reduce((s, r) => s + r[k], 0);
  return { lines: L, ratio: sum('ours') / sum('mediapipe') };
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  const args = process.argv.slice(2);
  const ri = args.indexOf('--reps');
  const reps = ri >= 0 ? Number(args.splice(ri, 2)[1]) : 3;
  const missing = cliBenchMissing();
  if (missing) throw new Error(missing);
  const { lines, ratio } = cliTable(measureCliVsMediapipe(args, { reps }));
  console.log(lines.join('\n'));
  console.log(`all clips: ${ratio.toFixed(2)}× (goal ≤ 0.5×), median of ${reps} alternating runs each`);
}
