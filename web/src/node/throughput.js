// Throughput of the whole pipeline (detector/tracker + pose + crop + AU model, one thread: what one
// `aumotion track` job does per frame) on 640x480 frames held in memory, so decoding is not timed.
//
//   const clip = loadClip('a.mp4');                 // or syntheticClip()
//   const r = await measureThroughput(clip);         // { fps, realtime, msPerFrame: { mean, p50, p95 }, ... }
import { spawnSync } from 'node:child_process';
import { basename } from 'node:path';
import { createAumotion } from '../pipeline.js';
import { AumotionError } from '../aumotionError.js';
import { probe } from './ffmpegSource.js';

export const BENCH_WIDTH = 640, BENCH_HEIGHT = 480;

/**
 * Decodes up to `maxFrames` frames of a video, letterboxed to width x height RGBA.
 * @returns {{ name: string, frames: Uint8Array[], width: number, height: number, fps: number }}
 */
export function loadClip(path, { width = BENCH_WIDTH, height = BENCH_HEIGHT, maxFrames = 150 } = {}) {
  const info = probe(path);
  const vf = `scale=${width}:${height}:force_original_aspect_ratio=decrease,pad=${width}:${height}:(ow-iw)/2:(oh-ih)/2`;
  const r = spawnSync('ffmpeg', ['-v', 'error', '-nostdin', '-i', path, '-map', '0:v:0', '-frames:v', String(maxFrames), '-vf', vf,
    '-f', 'rawvideo', '-pix_fmt', 'rgba', 'pipe:1'], { maxBuffer: maxFrames * width * height * 4 + 1024 });
  const size = width * height * 4;
  const frames = [];
  for (let off = 0; r.stdout && off + size <= r.stdout.length; off += size) frames.push(new Uint8Array(r.stdout.buffer, r.stdout.byteOffset + off, size));
  if (!frames.length) throw new AumotionError('DECODE', `${path}: cannot decode (${String(r.stderr ?? '').trim().split('\n')[0] || `ffmpeg exit ${r.status}`})`);
  return { name: basename(path), frames, width, height, fps: info.fps || 30 };
}

/**
 * A synthetic test pattern (moving gradients and bars, no face): the detector runs on every frame
 * and no AU inference happens, so it measures the no-face path, not tracking.
 */
export function syntheticClip({ width = BENCH_WIDTH, height = BENCH_HEIGHT, count = 90, fps = 30 } = {}) {
  const frames = [];
  for (let i = 0; i < count; i++) {
    const f = new Uint8Array(width * height * 4);
    for (let y = 0, o = 0; y < height; y++) {
      for (let x = 0; x < width; x++, o += 4) {
        const bar = ((x + 4 * i) >> 5) & 1 ? 60 : 0;
        f[o] = (x + 3 * i) & 255;
        f[o + 1] = ((y >> 1) + bar + 2 * i) & 255;
        f[o + 2] = ((x ^ y) + i) & 255;
        f[o + 3] = 255;
      }
    }
    frames.push(f);
  }
  return { name: 'synthetic test pattern (no face)', frames, width, height, fps };
}

function percentile(sorted, p) {
  return sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))];
}

/**
 * Runs the clip through a pipeline `passes` times after one untimed warm-up pass (each pass from a
 * reset pipeline, like a new video) and times every `process()` call.
 * @param {{ name: string, frames: Uint8Array[], width: number, height: number, fps: number }} clip
 * @param {{ passes?: number, pipeline?: import('../pipeline.js').Aumotion }} [opts] default: a new one-thread pipeline
 * @returns {Promise<{ clip: string, width: number, height: number, frames: number, framesWithFace: number,
 *   passes: number, msPerFrame: { mean: number, p50: number, p95: number }, fps: number, clipFps: number, realtime: number }>}
 */
export async function measureThroughput(clip, { passes = 3, pipeline } = {}) {
  const own = !pipeline;
  pipeline ??= await createAumotion({ au: { threads: 1 } });
  const times = [];
  let faces = 0;
  try {
    for (let pass = 0; pass <= passes; pass++) {
      pipeline.reset();
      faces = 0;
      for (let i = 0; i < clip.frames.length; i++) {
        const t0 = performance.now();
        const f = await pipeline.process(clip.frames[i], clip.width, clip.height, (i * 1000) / clip.fps);
        if (pass > 0) times.push(performance.now() - t0);
        if (f.face) faces++;
      }
    }
  } finally {
    if (own) await pipeline.dispose();
  }
  const sorted = times.slice().sort((a, b) => a - b);
  const mean = times.reduce((s, t) => s + t, 0) / times.length;
  const r3 = (v) => Math.round(v * 1000) / 1000;
  return {
    clip: clip.name, width: clip.width, height: clip.height, frames: clip.frames.length, framesWithFace: faces, passes,
    msPerFrame: { mean: r3(mean), p50: r3(percentile(sorted, 0.5)), p95: r3(percentile(sorted, 0.95)) },
    fps: r3(1000 / mean), clipFps: clip.fps, realtime: r3(1000 / mean / clip.fps),
  };
}
