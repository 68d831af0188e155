// Node-only frame source: decodes images and videos to RGBA with the system's ffmpeg/ffprobe.
// Frames are streamed (one frame of memory at a time), so long videos stay bounded.
import { spawn, spawnSync } from 'node:child_process';
import { closeSync, openSync, readSync, statSync } from 'node:fs';
import { AumotionError } from '../aumotionError.js';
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
 * probe(), without blocking: the CLI starts it while the pipeline loads (WASM compile, models), so
 * the ffprobe process (~0.1-0.2 s) overlaps that instead of adding to it.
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

/** Frames decoded ahead of the one being processed (bounded memory: this many + 2 frame buffers). */
const READ_AHEAD = 4;

/**
 * Async iterator over RGBA frames: { index, time (ms), data (Uint8Array, valid until the next frame is
 * asked for), width, height }. ffmpeg decodes up to READ_AHEAD frames ahead into a small pool of
 * buffers, so it works while the pipeline does: pulled chunk by chunk instead (the pipe holds 64 KB
 * of a 1 MB frame), the main thread waited on it for about a fifth of a clip's time.
 * Throws an AumotionError (TRUNCATED, DECODE) if ffmpeg fails (corrupt data, unsupported codec) before the end.
 */
export async function* decodeFrames(path, info = probe(path)) {
  const { width, height } = info;
  const frameBytes = width * height * 4;
  const proc = spawn('ffmpeg', ['-v', 'error', '-nostdin', '-i', path, '-map', '0:v:0', '-vsync', 'passthrough', '-f', 'rawvideo', '-pix_fmt', 'rgba', 'pipe:1'], { stdio: ['ignore', 'pipe', 'pipe'] });
  let stderr = '';
  proc.stderr.on('data', (d) => { if (stderr.length < 16384) stderr += d; });
  let spawnError = null;
  proc.on('error', (err) => { spawnError = err; });
  const exited = new Promise((resolve) => proc.on('close', (code) => resolve(code)));
  const free = Array.from({ length: READ_AHEAD + 2 }, () => new Uint8Array(frameBytes));
  const ready = [];
  let filling = null, filled = 0, ended = false, wake = null;
  const notify = () => { const w = wake; wake = null; w?.(); };
  const out = proc.stdout;
  out.on('data', (chunk) => {
    for (let off = 0; off < chunk.length;) {
      // A chunk may hold several small frames: past the pool, a buffer more (freed with the frame).
      filling ??= free.pop() ?? new Uint8Array(frameBytes);
      const n = Math.min(frameBytes - filled, chunk.length - off);
      filling.set(chunk.subarray(off, off + n), filled);
      filled += n;
      off += n;
      if (filled === frameBytes) {
        ready.push(filling);
        filling = null;
        filled = 0;
      }
    }
    if (ready.length >= READ_AHEAD) out.pause(); // ffmpeg waits on the full pipe
    notify();
  });
  out.on('end', () => { ended = true; notify(); });
  out.on('error', () => { ended = true; notify(); }); // ffmpeg's exit code and stderr say why
  let index = 0, lent = null;
  const dt = info.fps > 0 ? 1000 / info.fps : 0;
  try {
    for (;;) {
      if (lent) {
        if (free.length < READ_AHEAD + 2) free.push(lent);
        lent = null;
      }
      if (ready.length < READ_AHEAD && out.isPaused()) out.resume();
      while (!ready.length && !ended) await new Promise((resolve) => { wake = resolve; });
      if (!ready.length) break;
      lent = ready.shift();
      yield { index, time: index * dt, data: lent, width, height };
      index++;
    }
  } finally {
    if (proc.exitCode === null) proc.kill('SIGKILL');
  }
  const code = await exited;
  const missing = missingTool(spawnError);
  if (missing) throw missing;
  const reason = ffmpegReason(stderr) || (code !== 0 ? `ffmpeg exit ${code}` : '');
  // A truncated file: the demuxer reports the missing data ("partial file"); frames short of the
  // container's count with decode errors is a corrupt one. Either way no partial track is returned.
  const short = info.frames > 0 && index < info.frames;
  const frames = index ? `only ${index} of its ${info.frames} frames could be decoded` : 'not one of its frames could be decoded';
  if (short && /partial file/i.test(stderr)) throw new AumotionError('TRUNCATED', `${path}: the video is truncated (the file ends early): ${frames}`);
  if (short && reason) throw new AumotionError('DECODE', `${path}: the video is corrupt: ${frames} (${reason})`);
  if (index === 0) throw new AumotionError('DECODE', `${path}: cannot decode${reason ? ` (${reason})` : ': no frames could be decoded'}`);
}
