// The face tracker task: detector + SDM 68-point landmarks + EPnP head pose, in WebAssembly.
//
//   const tracker = await createFaceTracker();
//   const frame = tracker.process(rgba, width, height, timeMs);
//
// `process` returns the same TrackerFrame object every call (its typed arrays are overwritten):
// nothing is allocated per frame. Copy what you keep, or use frameToJSON().
import { ASSET_URLS, loadBytes } from './assets.js';
import { loadCore, withHeapBytes } from './core.js';
import { trackFrameJSON } from './trackSchema.js';

// Offsets into the core's result array (wasm/src/capi.cpp).
const R = { face: 0, mode: 1, confidence: 2, box: 3, landmarks: 7, quaternion: 143, yawPitchRoll: 147, translation: 150, reproj: 153, poseOk: 154 };
const MODES = ['none', 'detected', 'tracked'];
const OPTION_KEYS = { acquireThreshold: 0, keepThreshold: 1, minEyeDistance: 2, detectorMaxInputSide: 3, detectorMinNeighbors: 4, detectorScaleFactor: 5 };
export const MAX_FRAME_SIDE = 8192;

/**
 * @typedef {object} HeadPose
 * @property {Float32Array} quaternion   [x, y, z, w], three.js convention (+x right, +y up, +z to the viewer)
 * @property {Float32Array} yawPitchRoll degrees: yaw > 0 subject turns to their left, pitch > 0 looks up, roll > 0 counter-clockwise as seen
 * @property {Float32Array} translation  millimetres in the three.js camera frame (z < 0 in front of the camera)
 * @property {number} reprojectionError  RMS pixels
 * @property {boolean} ok
 *
 * @typedef {object} TrackerFrame
 * @property {number} time       caller's timestamp (ms)
 * @property {boolean} face
 * @property {'none'|'detected'|'tracked'} mode
 * @property {number} confidence 0..1
 * @property {Float32Array} box        [x, y, w, h] of the landmarks, pixels
 * @property {Float32Array} landmarks  68 x (x, y) interleaved, pixels, 0-indexed, iBUG order
 * @property {HeadPose} pose
 *
 * @typedef {object} TrackerOptions
 * @property {number} [acquireThreshold]     confidence to accept a newly detected face
 * @property {number} [keepThreshold]        confidence to keep tracking a face
 * @property {number} [minEyeDistance]       pixels
 * @property {number} [detectorMaxInputSide] the detector runs on the frame scaled down to this side (pixels)
 * @property {number} [detectorMinNeighbors]
 * @property {number} [detectorScaleFactor]
 *
 * @typedef {object} FaceTrackerOptions
 * @property {string|URL|Uint8Array} [sdmModel]     default: the package's models/sdm68.bin
 * @property {string|URL|Uint8Array} [faceDetector] default: the package's models/face_detector.bin
 * @property {string|URL|Uint8Array} [wasm]         default: the package's wasm/dist/aumotion_core.wasm
 * @property {TrackerOptions} [options]
 */

export class FaceTracker {
  /** @param {object} core @param {number} handle */
  constructor(core, handle) {
    this._core = core;
    this._h = handle;
    this._resultPtr = core._au_tracker_result(handle) >> 2;
    /** @type {TrackerFrame} */
    this.frame = {
      time: 0, face: false, mode: 'none', confidence: 0,
      box: new Float32Array(4), landmarks: new Float32Array(136),
      pose: { quaternion: new Float32Array(4), yawPitchRoll: new Float32Array(3), translation: new Float32Array(3), reprojectionError: 0, ok: false },
    };
  }

  /**
   * Tracks the face in one frame. `pixels`: RGBA (w*h*4) or gray (w*h) bytes, or an ImageData.
   * @param {Uint8Array|Uint8ClampedArray|ImageData} pixels
   * @param {number} width
   * @param {number} height
   * @param {number} [timeMs]
   * @returns {TrackerFrame} the tracker's reused frame object
   */
  process(pixels, width, height, timeMs = 0) {
    const channels = this._upload(pixels, width, height);
    const rc = this._core._au_tracker_process(this._h, width, height, channels);
    if (rc < 0) throw new Error(`aumotion: ${this._error()}`);
    return this._read(timeMs);
  }

  /** One fit from a given face box [x, y, w, h] (no tracking); prior 'landmarks' or 'detector'. */
  fitBox(pixels, width, height, box, { prior = 'detector' } = {}) {
    if (!box || typeof box.length !== 'number' || box.length < 4) throw new TypeError('aumotion: fitBox needs a box [x, y, w, h]');
    const channels = this._upload(pixels, width, height);
    const rc = this._core._au_tracker_fit_box(this._h, width, height, channels, box[0], box[1], box[2], box[3], prior === 'detector' ? 1 : 0);
    if (rc < 0) throw new Error(`aumotion: fitBox failed (${rc}): ${this._error()}`);
    return this._read(0);
  }

  /**
   * The aligned RGB face crop (size x size x 3) of the last processed frame, made from its
   * landmarks by the core (the AU regressor's input). Null when the frame had no face. The
   * returned view points into WASM memory: use it before the next call.
   * @param {number} size
   * @returns {Uint8Array|null}
   */
  crop(size) {
    if (!this._lastWidth) return null;
    const ptr = this._core._au_tracker_crop(this._h, this._lastWidth, this._lastHeight, this._lastChannels, size);
    return ptr ? this._core.HEAPU8.subarray(ptr, ptr + size * size * 3) : null;
  }

  /** Forget the tracked face (next frame runs the detector). */
  reset() { this._core._au_tracker_reset(this._h); }

  /**
   * Tune thresholds and the detector; see OPTION_KEYS.
   * @param {TrackerOptions} options
   */
  setOptions(options) {
    for (const [name, value] of Object.entries(options)) {
      const key = OPTION_KEYS[name];
      if (key === undefined) throw new Error(`aumotion: unknown tracker option "${name}"`);
      if (this._core._au_tracker_set_option(this._h, key, value) !== 0) throw new Error(`aumotion: bad value ${value} for ${name}`);
    }
  }

  /** Camera intrinsics in pixels (default: focal = max(width, height), centred principal point). */
  setIntrinsics({ fx, fy, cx, cy }) { this._core._au_tracker_set_intrinsics(this._h, fx, fy, cx, cy); }

  dispose() {
    if (this._h) this._core._au_tracker_destroy(this._h);
    this._h = 0;
  }

  _upload(pixels, width, height) {
    if (!this._h) throw new Error('aumotion: the tracker was disposed');
    const data = pixels?.data instanceof Uint8ClampedArray ? pixels.data : pixels;
    if (!(data instanceof Uint8Array || data instanceof Uint8ClampedArray)) throw new TypeError('aumotion: pixels must be a Uint8Array, Uint8ClampedArray or ImageData');
    if (!Number.isInteger(width) || !Number.isInteger(height) || width < 1 || height < 1 || width > MAX_FRAME_SIDE || height > MAX_FRAME_SIDE) {
      throw new RangeError(`aumotion: frame size ${width}x${height} is not between 1x1 and ${MAX_FRAME_SIDE}x${MAX_FRAME_SIDE}`);
    }
    const channels = data.length === width * height * 4 ? 4 : data.length === width * height ? 1 : 0;
    if (!channels) throw new RangeError(`aumotion: ${data.length} bytes is neither RGBA nor gray for ${width}x${height}`);
    const ptr = this._core._au_tracker_frame_buffer(this._h, width, height, channels);
    if (!ptr) throw new Error('aumotion: cannot allocate the frame buffer');
    this._core.HEAPU8.set(data, ptr); // HEAPU8 is re-read: memory may have grown
    this._lastWidth = width;
    this._lastHeight = height;
    this._lastChannels = channels;
    return channels;
  }

  _read(timeMs) {
    const r = this._core.HEAPF32.subarray(this._resultPtr, this._resultPtr + 155);
    const f = this.frame;
    f.time = timeMs;
    f.face = r[R.face] > 0;
    f.mode = MODES[r[R.mode]] ?? 'none';
    f.confidence = r[R.confidence];
    f.box.set(r.subarray(R.box, R.box + 4));
    f.landmarks.set(r.subarray(R.landmarks, R.landmarks + 136));
    f.pose.quaternion.set(r.subarray(R.quaternion, R.quaternion + 4));
    f.pose.yawPitchRoll.set(r.subarray(R.yawPitchRoll, R.yawPitchRoll + 3));
    f.pose.translation.set(r.subarray(R.translation, R.translation + 3));
    f.pose.reprojectionError = r[R.reproj];
    f.pose.ok = r[R.poseOk] > 0;
    return f;
  }

  _error() { return readCString(this._core, this._core._au_tracker_error(this._h)); }
}

function readCString(core, ptr) {
  const heap = core.HEAPU8;
  let end = ptr;
  while (heap[end]) end++;
  return new TextDecoder().decode(heap.subarray(ptr, end));
}

/**
 * Creates a tracker. Models default to the ones shipped in models/; pass URLs or bytes to override.
 * @param {FaceTrackerOptions} [opts]
 * @returns {Promise<FaceTracker>}
 */
export async function createFaceTracker({ sdmModel, faceDetector, wasm, options } = {}) {
  const [core, sdm, det] = await Promise.all([
    loadCore({ wasm }),
    loadBytes(sdmModel ?? ASSET_URLS.sdmModel, 'SDM landmark model'),
    loadBytes(faceDetector ?? ASSET_URLS.faceDetector, 'face detector model'),
  ]);
  const handle = core._au_tracker_create();
  if (!handle) throw new Error('aumotion: out of WebAssembly memory');
  const tracker = new FaceTracker(core, handle);
  try {
    load(core, handle, sdm, core._au_tracker_load_sdm, tracker);
    load(core, handle, det, core._au_tracker_load_detector, tracker);
    if (options) tracker.setOptions(options);
  } catch (err) {
    tracker.dispose();
    throw err;
  }
  return tracker;
}

function load(core, handle, bytes, fn, tracker) {
  const rc = withHeapBytes(core, bytes, (ptr, n) => fn(handle, ptr, n));
  if (rc !== 0) throw new Error(`aumotion: ${tracker._error()}`);
}

/** Solves head pose from 68 landmarks (pixels, interleaved) against the mean face; null when it cannot (e.g. NaN/inf landmarks). */
export async function solveHeadPose(landmarks, width, height) {
  if (!landmarks || typeof landmarks.length !== 'number' || landmarks.length < 136) {
    throw new RangeError(`aumotion: solveHeadPose needs 68 landmarks (136 numbers, x and y interleaved), got ${landmarks?.length ?? landmarks}`);
  }
  const core = await loadCore();
  const pts = core._malloc(136 * 4), out = core._malloc(11 * 4);
  try {
    core.HEAPF32.set(landmarks.length === 136 ? landmarks : Array.prototype.slice.call(landmarks, 0, 136), pts >> 2); // never past the 136 floats
    if (core._au_solve_pose(pts, width, height, out) !== 0) return null;
    const o = core.HEAPF32.slice(out >> 2, (out >> 2) + 11);
    return { quaternion: o.slice(0, 4), yawPitchRoll: o.slice(4, 7), translation: o.slice(7, 10), reprojectionError: o[10], ok: true };
  } finally {
    core._free(pts);
    core._free(out);
  }
}

/** The `aumotion track` JSON frame for a TrackerFrame (plain arrays, rounded; no `aus`). */
export function frameToJSON(frame, index) {
  return trackFrameJSON(index, frame, { withAus: false });
}
