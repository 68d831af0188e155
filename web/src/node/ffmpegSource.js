// Node-only frame source: decodes images and videos to RGBA with the system's ffmpeg/ffprobe.
// Frames are streamed through a ring of a few frames (openVideo), so long videos stay bounded.
import { spawn, spawnSync } from 'node:child_process';
import { Worker } from 'node:worker_threads';
import { closeSync, openSync, readSync, statSync } from 'node:fs';
import { AumotionError, fromErrorData } from '../aumotionError.js';
import { looksLikeMp4, looksLikeText } from '../mediaSniff.js';


const NO_FFMPEG = 'ffmpeg and ffprobe are needed to decode media: install ffmpeg (e.g. apt-get install ffmpeg)';

/**
 * The AumotionError (NO_FFMPEG) for a spawn that failed because the tool is not installed, else null.
 * Read from the real call's spawn error rather than a `-version` check first: each extra process
 * start costs about 0.1 s, which a one-photo `aumotion track` would pay twice.
 */
function missingTool(err) {
  return err?.code === 'ENOENT' ? new AumotionError('NO_FFMPEG', NO_FFMPEG) : null;
}

/** Width, height, fps and frame count of the first video stream of `path` (blocks while ffprobe runs). */
export function probe(path) {
  checkFile(path);
  return probeResult(path, spawnSync('ffprobe', probeArgs(path), { encoding: 'utf8' }));
}

/**
 * probe(), without blocking (the reader thread runs it beside ffmpeg's start).
 * @returns {Promise<ReturnType<typeof probe>>}
 */
export function probeAsync(path) {
  return new Promise((resolve, reject) => {
    checkFile(path);
    const proc = spawn('ffprobe', probeArgs(path), { stdio: ['ignore', 'pipe', 'pipe'] });
    let stdout = '', stderr = '', error = null;
    proc.stdout.on('data', (d) => { stdout += d; });
    proc.stderr.on('data', (d) => { if (stderr.length < 16384) stderr += d; });
    proc.on('error', (err) => { error = err; });
    proc.on('close', (status) => {
      try {
        resolve(probeResult(path, { status, stdout, stderr, error }));
      } catch (err) {
        reject(err);
      }
    });
  });
}

function checkFile(path) {
  let size;
  try {
    size = statSync(path).size;
  } catch {
    throw new AumotionError('NOT_FOUND', `${path}: no such file`);
  }
  if (size === 0) throw new AumotionError('EMPTY', `${path}: the file is empty`);
}

function probeArgs(path) {
  return ['-v', 'error', '-select_streams', 'v:0', '-show_entries',
    'stream=width,height,avg_frame_rate,r_frame_rate,nb_frames,codec_name:format=duration,format_name', '-of', 'json', path];
}

/** ffprobe's finished run ({ status, stdout, stderr, error }) -> the stream's facts, or the AumotionError. */
function probeResult(path, r) {
  const missing = missingTool(r.error);
  if (missing) throw missing;
  let info;
  try {
    info = JSON.parse(r.stdout || '{}');
  } catch {
    info = {};
  }
  const stream = info.streams?.[0];
  if (r.status !== 0 || !info.format) throw unreadable(path, r.stderr);
  if (!stream || !stream.width) throw new AumotionError('NO_VIDEO', `${path}: the file has no video track`);
  const fps = ratio(stream.avg_frame_rate) || ratio(stream.r_frame_rate) || 0;
  const isImage = /image2|png_pipe|jpeg_pipe|webp_pipe|bmp_pipe|tiff_pipe|gif/.test(info.format.format_name ?? '') && !(Number(stream.nb_frames) > 1);
  const duration = Number(info.format.duration) || 0;
  const frames = isImage ? 1 : Number(stream.nb_frames) || Math.round(duration * fps) || 0;
  return { width: stream.width, height: stream.height, fps: isImage ? 0 : fps, frames, codec: stream.codec_name, isImage };
}

/** The first bytes of a file (for a more specific message than ffprobe's). */
function head(path, n = 512) {
  const fd = openSync(path, 'r');
  try {
    const buf = Buffer.alloc(n);
    return buf.subarray(0, readSync(fd, buf, 0, n, 0));
  } finally {
    closeSync(fd);
  }
}

/** An AumotionError for a file ffprobe cannot open: text, a truncated MP4/MOV, or ffprobe's reason. */
function unreadable(path, stderr) {
  let bytes = Buffer.alloc(0);
  try { bytes = head(path); } catch { /* unreadable: ffprobe's reason below */ }
  const reason = ffmpegReason(stderr);
  if (looksLikeMp4(bytes) && /moov atom not found/i.test(stderr)) {
    return new AumotionError('TRUNCATED', `${path}: the MP4/MOV file is truncated or incomplete: its index (the moov atom) is missing, e.g. because the recording or the download was interrupted`);
  }
  if (looksLikeText(bytes)) return new AumotionError('NOT_MEDIA', `${path}: not a readable image or video: the file contains text`);
  return new AumotionError('NOT_MEDIA', `${path}: not a readable image or video (${reason || 'unknown format'})`);
}

/** ffmpeg's first error line without the "[h264 @ 0x55...] " context prefix. */
function ffmpegReason(stderr) {
  const line = String(stderr ?? '').split('\n').map((l) => l.trim()).find((l) => l && !/^\S+: Invalid data found when processing input$/.test(l))
    ?? firstLine(stderr);
  return line.replace(/^\[([\w,]+) @ 0x[0-9a-f]+\]\s*/i, (_, who) => (who === 'NULL' ? '' : `${who.split(',')[0]}: `));
}

function ratio(s) {
  const [a, b] = String(s ?? '').split('/').map(Number);
  return b ? a / b : Number(a) || 0;
}

function firstLine(s) {
  return String(s ?? '').trim().split('\n')[0];
}

/** Frames decoded ahead of the one being processed (bounded memory: this many + 2 frame slots). */
const READ_AHEAD = 4;
const SLOTS = READ_AHEAD + 2; // the ring: the frames ahead, the one lent out, the one being written

/** The ring's control words (videoReaderWorker.js): frames written, frames given back, no more frames. */
export const WRITTEN = 0, CONSUMED = 1, ENDED = 2;

/** ffmpeg decoding the first video stream of `path` to raw RGBA on its stdout. */
export function decodeArgs(path) {
  return ['-v', 'error', '-nostdin', '-i', path, '-map', '0:v:0', '-vsync', 'passthrough', '-f', 'rawvideo', '-pix_fmt', 'rgba', 'pipe:1'];
}

/**
 * Opens `path` now: ffprobe and ffmpeg start at once, on a reader thread (videoReaderWorker.js) that
 * keeps up to READ_AHEAD decoded frames ready while the caller tracks the current one (the CLI opens
 * its input before the pipeline loads, so both processes start during that).
 * `info`: probe()'s facts (rejects with its AumotionError). `frames`: iterate once (an async iterator
 * over { index, time (ms), data (Uint8Array, valid until the next frame is asked for), width, height }),
 * or close() it. The iteration throws an AumotionError (TRUNCATED, DECODE, NO_FFMPEG) if ffmpeg fails
 * (corrupt data, unsupported codec) before the end.
 * @returns {{ info: Promise<ReturnType<typeof probe>>, frames: AsyncIterable<object> & { close: () => Promise<void> } }}
 */
export function openVideo(path) {
  try {
    checkFile(path);
  } catch (err) {
    const info = Promise.reject(err);
    info.catch(() => {});
    return { info, frames: { async *[Symbol.asyncIterator]() { await info; }, close: async () => {} } };
  }
  const reader = startReader(path);
  let started = false;
  const frames = {
    async *[Symbol.asyncIterator]() {
      if (started) throw new AumotionError('BAD_ARGUMENT', 'the frames of an opened video can be read once');
      started = true;
      yield* readFrames(path, reader);
    },
    close: () => (started ? Promise.resolve() : reader.stop()),
  };
  return { info: reader.info, frames };
}

/**
 * The reader thread for `path` (videoReaderWorker.js): `info` (the probe; with it, `ring` is set),
 * `ended` (its end message: ffmpeg's exit code, stderr, spawn error), `stop()`, `gone()`.
 */
function startReader(path) {
  const worker = new Worker(new URL('./videoReaderWorker.js', import.meta.url), { workerData: { path, slots: SLOTS } });
  const reader = { ring: null, endMessage: null, gone: () => reader.endMessage !== null || worker.threadId < 0 };
  const exited = new Promise((resolve) => worker.once('exit', resolve));
  reader.ended = new Promise((resolve, reject) => {
    worker.on('message', (m) => { if (m.type === 'end') resolve(reader.endMessage = m); });
    worker.once('error', reject);
    exited.then(() => resolve(reader.endMessage ?? { code: null, stderr: '', spawnError: null }));
  });
  reader.info = new Promise((resolve, reject) => {
    worker.on('message', (m) => {
      if (m.type === 'info') {
        reader.ring = { control: new Int32Array(m.control), pixels: new Uint8Array(m.pixels) };
        resolve(m.info);
      } else if (m.type === 'probeError') reject(fromErrorData(m.error));
    });
    worker.once('error', (err) => reject(new AumotionError('DECODE', `${path}: the video reader failed: ${err.message}`)));
    exited.then(() => reject(new AumotionError('DECODE', `${path}: the video reader stopped`))); // no-op once settled
  });
  reader.ended.catch(() => {});
  reader.info.catch(() => {});
  reader.stop = async () => {
    worker.postMessage('stop');
    await exited;
  };
  return reader;
}

/** The frames from the reader's ring, each slot given back when the next frame is asked for; then the decode's outcome. */
async function* readFrames(path, reader) {
  let index = 0, done = false;
  try {
    const { width, height, fps } = await reader.info;
    const frameBytes = width * height * 4;
    const dt = fps > 0 ? 1000 / fps : 0;
    const { control, pixels } = reader.ring;
    for (;; index++) {
      if (index > 0) {
        Atomics.add(control, CONSUMED, 1); // the last frame's slot goes back to the reader
        Atomics.notify(control, CONSUMED);
      }
      if (!(await frameReady(control, index, reader))) break;
      const slot = (index % SLOTS) * frameBytes;
      yield { index, time: index * dt, data: pixels.subarray(slot, slot + frameBytes), width, height };
    }
    done = true;
  } finally {
    if (!done) await reader.stop();
  }
  decodeOutcome(path, await reader.info, index, await reader.ended);
}

/** Waits until frame `index` is in the ring (true) or no frame will come (false). */
async function frameReady(control, index, reader) {
  for (let written; (written = Atomics.load(control, WRITTEN)) <= index && !Atomics.load(control, ENDED);) {
    // `written` read once for the test and the wait, so a frame written in between is not missed;
    // the timeout only guards against a reader thread that died without a word.
    const r = Atomics.waitAsync(control, WRITTEN, written, 1000);
    if (r.async) await r.value;
    if (reader.gone()) break;
  }
  return Atomics.load(control, WRITTEN) > index;
}

/** After the last frame: the AumotionError for a failed or short decode, thrown; nothing otherwise. */
function decodeOutcome(path, info, index, { code, stderr, spawnError }) {
  const missing = missingTool(spawnError);
  if (missing) throw missing;
  const reason = ffmpegReason(stderr) || (code !== 0 && code !== null ? `ffmpeg exit ${code}` : '');
  // A truncated file: the demuxer reports the missing data ("partial file"); frames short of the
  // container's count with decode errors is a corrupt one. Either way no partial track is returned.
  const short = info.frames > 0 && index < info.frames;
  const frames = index ? `only ${index} of its ${info.frames} frames could be decoded` : 'not one of its frames could be decoded';
  if (short && /partial file/i.test(stderr)) throw new AumotionError('TRUNCATED', `${path}: the video is truncated (the file ends early): ${frames}`);
  if (short && reason) throw new AumotionError('DECODE', `${path}: the video is corrupt: ${frames} (${reason})`);
  if (index === 0) throw new AumotionError('DECODE', `${path}: cannot decode${reason ? ` (${reason})` : ': no frames could be decoded'}`);
}

/**
 * Async iterator over the RGBA frames of `path` (openVideo(path).frames).
 * Throws an AumotionError (NOT_FOUND, NOT_MEDIA, TRUNCATED, DECODE, ...) if the file cannot be read or decoded.
 */
export async function* decodeFrames(path) {
  yield* openVideo(path).frames;
}
