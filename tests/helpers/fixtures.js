// Test fixtures: real photos that ship with npm packages, synthetic clips made from them with a
// known motion, media files made with ffmpeg (and cut short), and the optional ../shared data
// (tests skip with a message when it is absent).
import { existsSync, readFileSync, writeFileSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import jpeg from 'jpeg-js';

export const ROOT = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
export const SHARED = join(ROOT, '..', 'shared', 'data');
export const HAVE_SHARED = existsSync(join(SHARED, 'landmarks', 'val'));
export const SKIP_SHARED = HAVE_SHARED ? false : 'needs ../shared/data (the development data set) — absent in a fresh clone';
export const HAVE_FFMPEG = spawnSync('ffmpeg', ['-version'], { stdio: 'ignore' }).status === 0;
export const SKIP_FFMPEG = HAVE_FFMPEG ? false : 'needs ffmpeg (apt-get install ffmpeg)';

/** A face-api demo photo (MIT, several faces each) decoded to RGBA. */
export function samplePhoto(n) {
  const path = join(ROOT, 'node_modules', '@vladmandic', 'face-api', 'demo', `sample${n}.jpg`);
  return { path, ...jpeg.decode(readFileSync(path), { useTArray: true, formatAsRGBA: true }) };
}

/**
 * RGBA frames of sample6's face moving and turning a little, the tests' and the benchmark's
 * synthetic clip: frame i is the photo scaled by 0.5 + scale[0]·sin(i/scale[1]), turned by
 * turn[0]·sin(i/turn[1]) rad, its point (x + pan[0]·sin(i/pan[1]), y) at the frame's centre.
 * Frames listed in `gap` are plain grey (no face).
 * @returns {Uint8Array[]}
 */
export function faceFrames(n, { width = 640, height = 480, x = 350, y = 650, scale = [0.03, 3], turn = [0.08, 4], pan = [15, 5], gap = [] } = {}) {
  const img = samplePhoto(6), frames = [];
  for (let i = 0; i < n; i++) {
    if (gap.includes(i)) { frames.push(new Uint8Array(width * height * 4).fill(128)); continue; }
    const s = 0.5 + scale[0] * Math.sin(i / scale[1]), ang = turn[0] * Math.sin(i / turn[1]);
    const a = s * Math.cos(ang), b = s * Math.sin(ang), cx = x + pan[0] * Math.sin(i / pan[1]);
    frames.push(warpFrame(img, { a, b, tx: cx - (a * width / 2 - b * height / 2), ty: y - (b * width / 2 + a * height / 2) }, width, height));
  }
  return frames;
}

/** faceFrames() encoded by ffmpeg as an H.264 clip at `path` (`faststart`: the index up front). */
export function writeFaceClip(path, { n = 10, fps = 10, faststart = false, ...motion } = {}) {
  const width = motion.width ?? 640, height = motion.height ?? 480;
  ffmpeg(['-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', `${width}x${height}`, '-r', String(fps), '-i', 'pipe:0',
    '-pix_fmt', 'yuv420p', ...(faststart ? ['-movflags', '+faststart'] : []), path], Buffer.concat(faceFrames(n, motion)));
}

/** Runs `ffmpeg -v error -y ...args` with `input` on its stdin; throws with ffmpeg's stderr if it fails. */
export function ffmpeg(args, input) {
  const r = spawnSync('ffmpeg', ['-v', 'error', '-y', ...args], { input, maxBuffer: 1 << 28 });
  if (r.status !== 0) throw new Error(`ffmpeg ${args.join(' ')}: ${r.stderr}`);
}

/** Writes the first `fraction` of the file `from` to `to`: a file cut short (an interrupted download or copy). */
export function cutFile(from, to, fraction) {
  const bytes = readFileSync(from);
  writeFileSync(to, bytes.subarray(0, Math.floor(bytes.length * fraction)));
}

/**
 * Renders a frame of `out` size from `src` through the affine map frame -> source
 * (x_s = a*x - b*y + tx, y_s = b*x + a*y + ty), bilinear, into `dst` (reused).
 */
export function warpFrame(src, sim, width, height, dst = new Uint8Array(width * height * 4)) {
  const { a, b, tx, ty } = sim;
  const sw = src.width, sh = src.height, s = src.data;
  for (let y = 0; y < height; y++) {
    for (let x = 0; x < width; x++) {
      let xs = a * x - b * y + tx, ys = b * x + a * y + ty;
      xs = Math.min(Math.max(xs, 0), sw - 1.001);
      ys = Math.min(Math.max(ys, 0), sh - 1.001);
      const x0 = xs | 0, y0 = ys | 0, fx = xs - x0, fy = ys - y0;
      const i00 = (y0 * sw + x0) * 4, i10 = i00 + 4, i01 = i00 + sw * 4, i11 = i01 + 4;
      const o = (y * width + x) * 4;
      for (let c = 0; c < 3; c++) {
        const top = s[i00 + c] + fx * (s[i10 + c] - s[i00 + c]);
        const bot = s[i01 + c] + fx * (s[i11 + c] - s[i01 + c]);
        dst[o + c] = top + fy * (bot - top);
      }
      dst[o + 3] = 255;
    }
  }
  return dst;
}

/** Inverse of a frame->source similarity: maps source points into the frame. */
export function invertSim({ a, b, tx, ty }) {
  const d = a * a + b * b;
  const ia = a / d, ib = -b / d;
  return { a: ia, b: ib, tx: -(ia * tx - ib * ty), ty: -(ib * tx + ia * ty) };
}

export function applySim({ a, b, tx, ty }, x, y) {
  return [a * x - b * y + tx, b * x + a * y + ty];
}

/** Mean landmark distance / outer-eye-corner distance (iBUG 37 and 46). */
export function nme(pred, gt) {
  const eye = Math.hypot(gt[2 * 45] - gt[2 * 36], gt[2 * 45 + 1] - gt[2 * 36 + 1]);
  let sum = 0;
  for (let i = 0; i < 68; i++) sum += Math.hypot(pred[2 * i] - gt[2 * i], pred[2 * i + 1] - gt[2 * i + 1]);
  return sum / 68 / eye;
}
