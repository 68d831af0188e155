// The pipeline behind a Web Worker, with the same frames out as createAumotion() in-thread.
//
//   const worker = await createAumotionWorker({ au: {}, smoothing: {} });
//   const frame = await worker.process(videoElementOrBitmapOrVideoFrame, timeMs);  // transferred
//   const result = await worker.processVideo(file, { onProgress, signal });        // every frame
//   const blob = await worker.download('json');
//
// Where module workers are unavailable, createAumotionWorker falls back to running in this thread
// (same API), so embedding pages need no special casing.
import { AumotionError, fromErrorData } from './aumotionError.js';

/**
 * What processVideo() resolves (`curves`: typed arrays, n = frames).
 * @typedef {object} VideoResult
 * @property {boolean} cancelled
 * @property {number} frames
 * @property {{ file: string, width: number, height: number, fps: number, frames: number }} [source]
 * @property {number} [seconds] processing time
 * @property {{ aus: Float32Array, yawPitchRoll: Float32Array, quaternion: Float32Array, face: Uint8Array, pose: Uint8Array, time: Float64Array }} [curves] n = frames: aus n×24, yawPitchRoll n×3, quaternion n×4, face (AUs present) and pose (solved) n, time ms n
 *
 * @typedef {{ crossOriginIsolated: boolean, auThreads: number, inWorker: boolean }} WorkerInfo
 */

const isVideoFrame = (x) => typeof VideoFrame !== 'undefined' && x instanceof VideoFrame;

// A <video>'s current frame as a VideoFrame where the browser has them: it stays in the decoder's or the
// camera's own format (I420, NV12), which the core converts cheaply (faceTracker.js loadVideoFrame), where
// an ImageBitmap is converted to RGBA first. Anything else, or a video without a frame yet, as an ImageBitmap.
async function capture(source, timeMs) {
  if (typeof VideoFrame !== 'undefined' && typeof HTMLVideoElement !== 'undefined' && source instanceof HTMLVideoElement) {
    try {
      return new VideoFrame(source, { timestamp: Math.round(timeMs * 1000) });
    } catch {
      // no current frame (not yet loaded) or not readable: createImageBitmap gives the error users know
    }
  }
  return createImageBitmap(source);
}

export class AumotionWorker {
  constructor(worker) {
    this._worker = worker;
    this._next = 1;
    this._pending = new Map();
    this._progress = new Map();
    this._frames = new Map();
    this.busy = false; // a live frame is in flight
    this.videoRunning = false;
    worker.onmessage = ({ data }) => this._receive(data);
    worker.onerror = (event) => this._failAll(new AumotionError('WORKER', `the aumotion worker failed: ${event.message ?? 'unknown error'}`));
  }

  _receive(data) {
    if (data.type === 'progress') return this._progress.get(data.id)?.(data);
    if (data.type === 'frame') return this._frames.get(data.id)?.(data.frame);
    const pending = this._pending.get(data.id);
    if (!pending) return;
    this._pending.delete(data.id);
    if (data.ok) pending.resolve(data.result);
    else pending.reject(fromErrorData(data.error));
  }

  _failAll(err) {
    for (const p of this._pending.values()) p.reject(err);
    this._pending.clear();
  }

  _call(type, payload = {}, transfer = []) {
    const id = this._next++;
    return { id, promise: new Promise((resolve, reject) => {
      this._pending.set(id, { resolve, reject });
      this._worker.postMessage({ id, type, ...payload }, transfer);
    }) };
  }

  init(options) { return this._call('init', { options }).promise; }

  /**
   * Processes one camera/video frame. `source`: an ImageBitmap or VideoFrame (transferred: it is
   * closed for the caller) or a <video>/<canvas>/<img> (captured first: a <video> as a VideoFrame, which
   * the core reads in the camera's own pixel format, the rest as an ImageBitmap).
   * @param {ImageBitmap|VideoFrame|ImageBitmapSource} source
   * @param {number} timeMs
   * @returns {Promise<import('./aumotionFrame.js').AumotionFrame>} a copy (yours to keep)
   */
  async process(source, timeMs) {
    if (this.videoRunning) throw new AumotionError('BUSY', 'a video is being processed; live frames wait until it finishes');
    const image = source instanceof ImageBitmap || isVideoFrame(source) ? source : await capture(source, timeMs);
    this.busy = true;
    try {
      return await this._call('frame', { image, time: timeMs }, [image]).promise;
    } finally {
      this.busy = false;
    }
  }

  /**
   * Starts a live take: every camera frame process() handles from now on is kept (in the worker),
   * timed from the take's first frame. Resolves { maxFrames } (the take's cap, MAX_TAKE_FRAMES).
   * @param {{ name?: string, calibration?: { baseline: number[], gain: number[] } }} [opts] `name`: the
   *   take's name in its files (source.file); `calibration`: the AuCalibration the take's AUs get
   * @returns {Promise<{ maxFrames: number }>}
   */
  startRecording({ name, calibration } = {}) { return this._call('take', { action: 'start', name, calibration }).promise; }

  /**
   * Ends the live take; it becomes what download() makes files of. Resolves like processVideo().
   * @returns {Promise<VideoResult>}
   */
  stopRecording() { return this._call('take', { action: 'stop' }).promise; }

  /** @returns {Promise<void>} */
  reset() { return this._call('reset').promise; }
  /** @param {{ minCutoff?: number, beta?: number }|false} smoothing @returns {Promise<void>} */
  setSmoothing(smoothing) { return this._call('smoothing', { smoothing }).promise; }

  /**
   * Processes every frame of a video file. Resolves { cancelled, source, frames, seconds, curves }
   * (curves: aus n*24, yawPitchRoll n*3, quaternion n*4, face n, time n, as typed arrays).
   * @param {Blob} file
   * @param {{ onProgress?: (p: { done: number, total: number, fps: number, latest: import('./aumotionFrame.js').AumotionFrame|null }) => void,
   *   onFrame?: (frame: import('./aumotionFrame.js').AumotionFrame) => void, signal?: AbortSignal }} [opts] `onFrame`: every frame's result, in order
   *   (without it, progress carries the latest frame about every 100 ms)
   * @returns {Promise<VideoResult>}
   */
  async processVideo(file, { onProgress, onFrame, signal } = {}) {
    if (this.videoRunning) throw new AumotionError('BUSY', 'a video is already being processed');
    this.videoRunning = true;
    const { id, promise } = this._call('video', { file, frames: Boolean(onFrame) });
    if (onProgress) this._progress.set(id, onProgress);
    if (onFrame) this._frames.set(id, onFrame);
    const abort = () => this._worker.postMessage({ id: 0, type: 'cancel', target: id });
    signal?.addEventListener('abort', abort, { once: true });
    if (signal?.aborted) abort();
    try {
      return await promise;
    } finally {
      this.videoRunning = false;
      this._progress.delete(id);
      this._frames.delete(id);
      signal?.removeEventListener('abort', abort);
    }
  }

  /**
   * The last processed video or recorded take as a Blob: 'json' (the `aumotion track` document), 'csv', or 'glb'
   * (`extra.avatar`: the avatar's bytes, `extra.mirror`, `extra.compress`: 'none' or 'meshopt');
   * 'frames' resolves the JSON frames.
   * @param {'json'|'csv'|'glb'|'frames'} format
   * @param {{ avatar?: Uint8Array, mirror?: boolean, compress?: 'none'|'meshopt' }} [extra]
   * @returns {Promise<any>} a Blob ('json', 'csv', 'glb') or the frames (an array of TrackFrame)
   */
  download(format, extra = {}) { return this._call('download', { format, ...extra }).promise; }

  dispose() {
    this._failAll(new AumotionError('DISPOSED', 'the pipeline was disposed'));
    this._worker.terminate();
  }
}

/**
 * The same protocol without a thread: for browsers or pages where a module worker cannot start
 * (no Worker, or a Content-Security-Policy without `worker-src 'self'`).
 */
class InThreadWorker {
  constructor() {
    this.onmessage = null;
    this.onerror = null;
    this._dispatch = import('./worker/pipelineHost.js').then(({ createPipelineHost }) => createPipelineHost((data) => queueMicrotask(() => this.onmessage?.({ data }))));
  }

  postMessage(data) { this._dispatch.then((dispatch) => dispatch(data)); }
  terminate() { this.postMessage({ id: 0, type: 'dispose' }); } // frees the tracker and the ORT session
}

async function start(worker, options) {
  const client = new AumotionWorker(worker);
  try {
    client.info = { ...(await client.init(options)), inWorker: !(worker instanceof InThreadWorker) };
    return client;
  } catch (err) {
    client.dispose();
    throw err;
  }
}

/**
 * Starts the pipeline in a module worker and loads the models there (options as createAumotion(),
 * plus `worker: false` to stay in this thread). Falls back to this thread if the worker cannot start.
 * `client.info` = { crossOriginIsolated, auThreads, inWorker }.
 * @param {import('./pipeline.js').AumotionOptions & { worker?: boolean }} [opts]
 * @returns {Promise<AumotionWorker & { info: WorkerInfo }>}
 */
export async function createAumotionWorker({ worker: useWorker = true, ...options } = {}) {
  if (useWorker && typeof Worker !== 'undefined') {
    let worker;
    try {
      worker = new Worker(new URL('./worker/aumotionWorker.js', import.meta.url), { type: 'module', name: 'aumotion' });
    } catch {
      worker = null; // blocked by CSP or unsupported: run in this thread
    }
    if (worker) {
      try {
        return await start(worker, options);
      } catch (err) {
        if (err.code !== 'WORKER') throw err; // a model error is the same in any thread
      }
    }
  }
  return start(new InThreadWorker(), options);
}
