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
import { CONSUMED, ENDED, WRITTEN, decodeArgs, probeAsync } from './ffmpegSource.js';

const { path, slots } = workerData;

// Both processes start now: ffmpeg's start-up and first frames overlap ffprobe's instead of following it.
const decoder = spawn('ffmpeg', decodeArgs(path), { stdio: ['ignore', 'pipe', 'pipe'] });
let stderr = '', spawnError = null;
decoder.stderr.on('data', (d) => { if (stderr.length < 16384) stderr += d; });
decoder.on('error', (err) => { spawnError = err; });

// Chunks of ffmpeg's output not yet in the ring, in order. stdout stays paused until the probe gives
// the frame size and whenever the ring is full; but when ffmpeg exits Node resumes a paused stdout
// (child_process flushStdio) and drops what nobody takes (a small image, decoded before its probe
// returns, lost its only frame), so every chunk is queued here: at most what the pipe held.
const queue = [];
let offset = 0; // into queue[0]
let eof = false; // ffmpeg's stdout ended
const out = decoder.stdout;
out.on('data', (chunk) => { queue.push(chunk); drain(); });
out.on('end', () => { eof = true; drain(); });
out.on('error', () => { eof = true; drain(); }); // ffmpeg's exit code and stderr say why
out.pause();

let ring = null; // { control, pixels, frameBytes } once probed
let filled = 0; // bytes of the frame being written
let waiting = false; // for a slot the reader gives back
let stopped = false, ended = false, exitCode;

parentPort.on('message', (m) => {
  if (m === 'stop') stop();
});
decoder.on('close', (code) => {
  exitCode = code;
  sendEnd();
});

probeAsync(path).then((info) => {
  if (stopped) return;
  const frameBytes = info.width * info.height * 4;
  const control = new Int32Array(new SharedArrayBuffer(16));
  const pixels = new SharedArrayBuffer(frameBytes * slots);
  ring = { control, pixels: new Uint8Array(pixels), frameBytes };
  parentPort.postMessage({ type: 'info', info, control: control.buffer, pixels });
  drain();
}, (err) => {
  parentPort.postMessage({ type: 'probeError', error: toErrorData(err) });
  stop();
});

function stop() {
  stopped = true;
  if (decoder.exitCode === null && decoder.signalCode === null) decoder.kill('SIGKILL');
  sendEnd();
}

// The end message goes once ffmpeg has exited and every frame it wrote is in the ring, or reading stopped.
let sent = false;
function sendEnd() {
  if (sent || !stopped && (exitCode === undefined || !ended)) return;
  sent = true;
  parentPort.postMessage({ type: 'end', code: exitCode, stderr, spawnError: spawnError && { code: spawnError.code, message: spawnError.message } });
  parentPort.close();
}

/** Moves queued output into the ring; waits for a slot when it is full; marks the end once all is in. */
function drain() {
  if (!ring || waiting || stopped) return;
  if (!take()) return waitForSlot();
  if (!eof) return out.resume();
  if (ended) return;
  ended = true;
  Atomics.store(ring.control, ENDED, 1);
  Atomics.notify(ring.control, WRITTEN);
  sendEnd();
}

/** Copies queued bytes into the ring until the queue is empty (true) or the ring is full (false). */
function take() {
  const { control, pixels, frameBytes } = ring;
  while (queue.length) {
    const chunk = queue[0];
    if (offset === chunk.length) {
      queue.shift();
      offset = 0;
      continue;
    }
    if (Atomics.load(control, WRITTEN) - Atomics.load(control, CONSUMED) >= slots) return false;
    const n = Math.min(frameBytes - filled, chunk.length - offset);
    pixels.set(chunk.subarray(offset, offset + n), (Atomics.load(control, WRITTEN) % slots) * frameBytes + filled);
    filled += n;
    offset += n;
    if (filled === frameBytes) {
      filled = 0;
      Atomics.add(control, WRITTEN, 1);
      Atomics.notify(control, WRITTEN);
    }
  }
  return true;
}

/** Waits (without blocking this thread's event loop) until the reader gives a slot back, then drains. */
function waitForSlot() {
  const { control } = ring;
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
}
