// The thread behind openVideo() (ffmpegSource.js): runs ffprobe and ffmpeg for one file and copies the
// decoded RGBA frames into a shared ring of frame slots. Its own thread, because the pipe holds 64 KB
// of a 1 MB frame: read from the tracking thread, the pipe is drained only between two frames, chunk
// by chunk, and the tracker waited on it 0.6-1.8 ms a frame (more than a fifth of a frame's time).
// Here ffmpeg is read while the tracker works, up to the ring's size ahead.
//
// Ring protocol (Int32Array `control` on a SharedArrayBuffer): [WRITTEN] frames complete in the ring
// (only this thread adds), [CONSUMED] frames the reader has given back (only the reader adds),
// [ENDED] 1 once no frame will follow. Frame n lives in slot n % slots.
import { parentPort, workerData } from 'node:worker_threads';
import { spawn } from 'node:child_process';
import { toErrorData } from '../aumotionError.js';
import { CONSUMED, ENDED, WRITTEN, decodeArgs, probeArgs, probeResult } from './ffmpegSource.js';

const { path, slots } = workerData;

// Both processes start now: ffmpeg's start-up and first frames overlap ffprobe's instead of following it.
const decoder = spawn('ffmpeg', decodeArgs(path), { stdio: ['ignore', 'pipe', 'pipe'] });
let stderr = '', spawnError = null, stopped = false;
decoder.stderr.on('data', (d) => { if (stderr.length < 16384) stderr += d; });
decoder.on('error', (err) => { spawnError = err; });
// Paused until the probe gives the frame size. When ffmpeg exits, Node resumes a paused stdout
// (child_process flushStdio) and drops what nobody takes: a small image is often decoded before its
// probe returns, so what arrives before the ring exists is kept here (at most what the pipe held).
const out = decoder.stdout;
const early = { chunks: [], ended: false };
const stream = { onData: (chunk) => early.chunks.push(chunk), onEnd: () => { early.ended = true; } };
out.on('data', (chunk) => stream.onData(chunk));
out.on('end', () => stream.onEnd());
out.on('error', () => stream.onEnd()); // ffmpeg's exit code and stderr say why
out.pause();

parentPort.on('message', (m) => {
  if (m === 'stop') stop();
});

function stop() {
  stopped = true;
  if (decoder.exitCode === null && decoder.signalCode === null) decoder.kill('SIGKILL');
  finished();
}

// The end message goes once ffmpeg has exited and every frame it wrote is in the ring (or reading stopped).
let exitCode, framesDone = false, sent = false;
function finished(code) {
  if (code !== undefined) exitCode = code;
  if (code === undefined && !stopped) framesDone = true;
  if (sent || !stopped && (exitCode === undefined || !framesDone)) return;
  sent = true;
  parentPort.postMessage({ type: 'end', code: exitCode, stderr, spawnError: spawnError && { code: spawnError.code, message: spawnError.message } });
  parentPort.close();
}
decoder.on('close', (code) => finished(code));

runProbe().then((info) => {
  if (!info || stopped) return stop();
  const frameBytes = info.width * info.height * 4;
  const control = new Int32Array(new SharedArrayBuffer(16));
  const pixels = new SharedArrayBuffer(frameBytes * slots);
  parentPort.postMessage({ type: 'info', info, control: control.buffer, pixels });
  pump(control, new Uint8Array(pixels), frameBytes);
});

function runProbe() {
  return new Promise((resolve) => {
    const proc = spawn('ffprobe', probeArgs(path), { stdio: ['ignore', 'pipe', 'pipe'] });
    let stdout = '', err = '', error = null;
    proc.stdout.on('data', (d) => { stdout += d; });
    proc.stderr.on('data', (d) => { if (err.length < 16384) err += d; });
    proc.on('error', (e) => { error = e; });
    proc.on('close', (status) => {
      try {
        resolve(probeResult(path, { status, stdout, stderr: err, error }));
      } catch (e) {
        parentPort.postMessage({ type: 'probeError', error: toErrorData(e) });
        resolve(null);
      }
    });
  });
}

function pump(control, ring, frameBytes) {
  let filled = 0; // bytes of the frame being written
  // Chunks not yet in the ring (the one it was full at, and any Node emits after ffmpeg exits, when it
  // resumes a paused stdout), in order; a wait for a free slot in progress; ffmpeg's stream ended.
  const queue = [...early.chunks];
  let offset = 0, waiting = false, eof = early.ended;
  const full = () => Atomics.load(control, WRITTEN) - Atomics.load(control, CONSUMED) >= slots;
  const end = () => {
    Atomics.store(control, ENDED, 1);
    Atomics.notify(control, WRITTEN);
    finished();
  };
  // Copies queued bytes into the ring until the queue is empty (true) or the ring is full (false).
  const take = () => {
    while (queue.length && !stopped) {
      const chunk = queue[0];
      if (offset === chunk.length) {
        queue.shift();
        offset = 0;
        continue;
      }
      if (full()) return false;
      const n = Math.min(frameBytes - filled, chunk.length - offset);
      ring.set(chunk.subarray(offset, offset + n), (Atomics.load(control, WRITTEN) % slots) * frameBytes + filled);
      filled += n;
      offset += n;
      if (filled === frameBytes) {
        filled = 0;
        Atomics.add(control, WRITTEN, 1);
        Atomics.notify(control, WRITTEN);
      }
    }
    return true;
  };
  const drain = () => {
    if (waiting || stopped) return;
    if (!take()) return waitForSlot();
    if (eof) return end();
    out.resume();
  };
  // Waits (without blocking this thread's event loop) until the reader gives a slot back.
  const waitForSlot = () => {
    out.pause();
    waiting = true;
    // The count read once, for both the test and the wait: a slot given back in between makes the
    // wait return at once instead of missing its wake-up.
    const seen = Atomics.load(control, CONSUMED);
    const r = Atomics.load(control, WRITTEN) - seen >= slots ? Atomics.waitAsync(control, CONSUMED, seen) : { async: false };
    const alive = setTimeout(() => {}, 2 ** 30); // a pending waitAsync alone does not keep this thread running
    const retry = () => {
      clearTimeout(alive);
      waiting = false;
      drain();
    };
    if (r.async) r.value.then(retry); else retry();
  };
  stream.onData = (chunk) => {
    queue.push(chunk);
    drain();
  };
  stream.onEnd = () => {
    eof = true;
    drain();
  };
  drain();
}
