// The face tracker task: detector + SDM 68-point landmarks + EPnP head pose, in WebAssembly.
//
//   const tracker = await createFaceTracker();
//   const frame = tracker.process(rgba, width, height, timeMs);
//
// `process` returns the same frame object every call (an AumotionFrame, aumotionFrame.js, whose
// typed arrays are overwritten): nothing is allocated per frame. Copy what you keep (copyFrame).
//
// The core's result layout, option keys, mode names and return codes are not copied here: the
// core reports them (coreAbi, from wasm/src/abi.hpp) and the tracker reads them once, when made.
import { ASSET_URLS, loadBytes } from './assets.js';
import { coreAbi, loadCore, readCString, withHeapBytes } from './core.js';
import { createFrame } from './aumotionFrame.js';
import { AumotionError } from './aumotionError.js';

/** The largest frame side the core takes, pixels (the core's `maxFrameSide`, which the tracker checks against). */
export const MAX_FRAME_SIDE = 8192;

// VideoColorSpace.matrix -> the core's name (abi.hpp AU_YUV_MATRICES): BT.601 goes by two names.
const YUV_MATRIX_OF = { smpte170m: 'bt601', bt470bg: 'bt601', bt709: 'bt709' };

// The AumotionError code of each of the core's return codes (abi.hpp AU_ERRORS, by name).
const STATUS_CODES = { args: 'BAD_ARGUMENT', size: 'BAD_ARGUMENT', model: 'MODEL', notReady: 'INTERNAL' };

/**
 * @typedef {object} TrackerOptions
 * @property {number} [acquireThreshold]     confidence to accept a newly detected face
 * @property {number} [keepThreshold]        confidence to keep tracking a face
 * @property {number} [minEyeDistance]       pixels
 * @property {number} [detectorMaxInputSide] the detector runs on the frame scaled down to this side (pixels)
 * @property {number} [detectorMinNeighbors]
 * @property {number} [detectorScaleFactor]
 * @property {number} [trackingRegionMargin] a tracked RGBA frame is converted to grey only this many outer-eye
 *   distances around the last face (default 0.8; a fit that needs more uses the whole frame: same landmarks)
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
    const abi = coreAbi(core);
    this._abi = abi;
    this._resultPtr = core._au_tracker_result(handle) >> 2;
    // Result offsets as plain numbers, so _read looks nothing up by name.
    const r = abi.result;
    this._at = {
      face: r.face.offset, mode: r.mode.offset, confidence: r.confidence.offset, box: r.box.offset, landmarks: r.landmarks.offset,
      quaternion: r.quaternion.offset, yawPitchRoll: r.yawPitchRoll.offset, translation: r.translation.offset,
      reprojectionError: r.reprojectionError.offset, poseOk: r.poseOk.offset,
    };
    /** The core's return codes -> AumotionError codes. */
    this._statusCodes = new Map(Object.entries(abi.status).map(([name, rc]) => [rc, STATUS_CODES[name] ?? 'INTERNAL']));
    /** The reused frame (`aus` stays null here: the AU stage is the pipeline's). */
    this.frame = createFrame();
    const f = this.frame, arrays = { box: f.box, landmarks: f.landmarks, quaternion: f.pose.quaternion, yawPitchRoll: f.pose.yawPitchRoll, translation: f.pose.translation };
    for (const [name, array] of Object.entries(arrays)) {
      if (r[name].length !== array.length) throw new AumotionError('INTERNAL', `the core's result field ${name} has ${r[name].length} values, the frame's ${array.length}`);
    }
  }

  /**
   * Tracks the face in one frame. `pixels`: RGBA (w*h*4) or gray (w*h) bytes, or an ImageData.
   * @param {Uint8Array|Uint8ClampedArray|ImageData} pixels
   * @param {number} width
   * @param {number} height
   * @param {number} [timeMs]
   * @returns {import('./aumotionFrame.js').AumotionFrame} the tracker's reused frame object
   */
  process(pixels, width, height, timeMs = 0) {
    return this._step(this._core._au_tracker_process, pixels, width, height, timeMs);
  }

  /** One fit from a given face box [x, y, w, h] (no tracking); prior 'landmarks' or 'detector'. */
  fitBox(pixels, width, height, box, { prior = 'detector' } = {}) {
    if (!box || typeof box.length !== 'number' || box.length < 4) throw new AumotionError('BAD_ARGUMENT', 'fitBox needs a box [x, y, w, h]');
    const channels = this._upload(pixels, width, height);
    const rc = this._core._au_tracker_fit_box(this._h, width, height, channels, box[0], box[1], box[2], box[3], prior === 'detector' ? 1 : 0);
    if (rc < 0) throw this._fail(rc, `fitBox failed (${rc}): ${this._error()}`);
    this.frame.index = 0; // one fit, not part of a sequence
    return this._read(0);
  }

  /**
   * Like process(), but tracking only: the core's built-in detector never runs. `frame.face` is
   * false when nothing is tracked or the face was lost; then run a detector (faceDetector.js) and
   * call acquire() with its boxes on the same frame.
   * @returns {import('./aumotionFrame.js').AumotionFrame}
   */
  track(pixels, width, height, timeMs = 0) {
    return this._step(this._core._au_tracker_track, pixels, width, height, timeMs);
  }

  /** One frame of the sequence through a core entry point (process or track): the next index. */
  _step(entry, pixels, width, height, timeMs) {
    const channels = this._upload(pixels, width, height);
    const rc = entry(this._h, width, height, channels);
    if (rc < 0) throw this._fail(rc, this._error());
    this.frame.index++;
    return this._read(timeMs);
  }

  /**
   * Starts tracking from detections (faceDetector.js: { upright: [x, y, w, h] the face's upright
   * 68-landmark box, roll?: radians about its centre }, or { box } for an upright face; best first,
   * at most 64): fits from each and keeps tracking the first whose fit passes the acquire threshold.
   * Call it on the frame that track() just saw (`pixels` null: the frame already uploaded).
   * @param {Uint8Array|Uint8ClampedArray|ImageData|null} pixels
   * @param {{ box: ArrayLike<number>, roll?: number }[]} detections
   * @returns {import('./aumotionFrame.js').AumotionFrame}
   */
  acquire(pixels, width, height, detections, timeMs = 0) {
    if (!Array.isArray(detections)) throw new AumotionError('BAD_ARGUMENT', 'acquire needs an array of { box, roll } detections');
    const n = Math.min(64, detections.length);
    const channels = this._upload(pixels, width, height);
    const core = this._core, ptr = n ? core._malloc(n * 5 * 4) : 0;
    if (n && !ptr) throw new AumotionError('OUT_OF_MEMORY', 'out of WebAssembly memory');
    try {
      for (let i = 0; i < n; i++) {
        const d = detections[i], b = d?.upright ?? d?.box;
        if (!b || b.length < 4) throw new AumotionError('BAD_ARGUMENT', `detection ${i} has no box [x, y, w, h]`);
        core.HEAPF32.set([b[0], b[1], b[2], b[3], d.roll ?? 0], (ptr >> 2) + 5 * i);
      }
      const rc = core._au_tracker_acquire(this._h, width, height, channels, ptr, n);
      if (rc < 0) throw this._fail(rc, `acquire failed (${rc}): ${this._error()}`);
    } finally {
      if (ptr) core._free(ptr);
    }
    return this._read(timeMs);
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

  /** Forget the tracked face (next frame runs the detector) and restart frame indices. */
  reset() {
    this._core._au_tracker_reset(this._h);
    this.frame.index = -1;
  }

  /**
   * Tune thresholds and the detector (the names of TrackerOptions, the core's option keys).
   * @param {TrackerOptions} options
   */
  setOptions(options) {
    this._live();
    const keys = this._abi.options;
    for (const [name, value] of Object.entries(options)) {
      if (!Object.hasOwn(keys, name)) throw new AumotionError('BAD_OPTION', `unknown tracker option "${name}" (known: ${Object.keys(keys).join(', ')})`);
      if (this._core._au_tracker_set_option(this._h, keys[name], value) !== 0) throw new AumotionError('BAD_OPTION', `bad value ${value} for ${name}: ${this._error()}`);
    }
  }

  /**
   * Camera intrinsics in pixels (default, until set: focal = max(width, height), centred principal
   * point). fx, fy must be > 0 and cx, cy finite, or it throws and nothing changes.
   */
  setIntrinsics({ fx, fy, cx, cy }) {
    this._live();
    const rc = this._core._au_tracker_set_intrinsics(this._h, fx, fy, cx, cy);
    if (rc < 0) throw this._fail(rc, `bad intrinsics fx=${fx} fy=${fy} cx=${cx} cy=${cy}: ${this._error()}`);
  }

  dispose() {
    if (this._h) this._core._au_tracker_destroy(this._h);
    this._h = 0;
  }

  _live() {
    if (!this._h) throw new AumotionError('DISPOSED', 'the tracker was disposed');
  }

  // The frame for a core call: `pixels` copied into the core's frame buffer, or null for the frame
  // already there (the last upload, or loadVideoFrame) when it has this size. Returns its channels.
  _upload(pixels, width, height) {
    this._live();
    if (pixels == null) {
      const channels = this.loadedChannels(width, height);
      if (channels) return channels;
      throw new AumotionError('BAD_ARGUMENT', `no ${width}x${height} frame is loaded (pass its pixels)`);
    }
    const data = pixels?.data instanceof Uint8ClampedArray ? pixels.data : pixels;
    if (!(data instanceof Uint8Array || data instanceof Uint8ClampedArray)) throw new AumotionError('BAD_ARGUMENT', 'pixels must be a Uint8Array, Uint8ClampedArray or ImageData');
    this._checkSize(width, height);
    const channels = data.length === width * height * 4 ? 4 : data.length === width * height ? 1 : 0;
    if (!channels) throw new AumotionError('BAD_ARGUMENT', `${data.length} bytes is neither RGBA nor gray for ${width}x${height}`);
    const ptr = this._core._au_tracker_frame_buffer(this._h, width, height, channels);
    if (!ptr) throw new AumotionError('OUT_OF_MEMORY', `cannot allocate the frame buffer for ${width}x${height}: ${this._error() || 'out of WebAssembly memory'}`);
    this._core.HEAPU8.set(data, ptr); // HEAPU8 is re-read: memory may have grown
    this._loaded(width, height, channels);
    return channels;
  }

  _checkSize(width, height) {
    const max = this._abi.maxFrameSide;
    if (!Number.isInteger(width) || !Number.isInteger(height) || width < 1 || height < 1 || width > max || height > max) {
      throw new AumotionError('BAD_ARGUMENT', `frame size ${width}x${height} is not between 1x1 and ${max}x${max}`);
    }
  }

  /** Channels (4 RGBA, 1 gray) of the frame the core holds if it is `width` x `height`, else 0. */
  loadedChannels(width, height) {
    return this._lastWidth === width && this._lastHeight === height ? this._lastChannels : 0;
  }

  _loaded(width, height, channels) {
    this._lastWidth = width;
    this._lastHeight = height;
    this._lastChannels = channels;
  }

  /**
   * Loads a decoded video frame (a WebCodecs VideoFrame, or a mediabunny VideoSample) of `width` x `height`
   * into the core in the decoder's own 4:2:0 layout, which the core converts to RGBA (wasm/src/yuv_frame.hpp):
   * in headless Chromium copying a 640x480 frame as RGBA costs ~2.7 ms, as I420 ~0.2 ms, and the core converts
   * only the pixels it reads (while tracking, the region around the face). Then call
   * track(), process() or acquire() with `pixels` null. Resolves false and loads nothing for a frame the
   * core does not convert (another pixel format or colour matrix, rotated, flipped, or another size):
   * read its RGBA instead (pixelReader.js). A frame size out of range is a BAD_ARGUMENT error, as for pixels.
   * @returns {Promise<boolean>}
   */
  async loadVideoFrame(frame, width, height) {
    this._live();
    this._checkSize(width, height);
    const layout = this._abi.yuvLayouts[frame?.format];
    const matrix = this._abi.yuvMatrices[YUV_MATRIX_OF[frame?.colorSpace?.matrix]];
    const rect = frame?.visibleRect;
    if (!layout || !matrix || frame.rotation || frame.flip || typeof frame.copyTo !== 'function') return false;
    if (rect && (rect.width !== width || rect.height !== height)) return false;
    const planes = this._yuvPlanes(frame.format, width, height);
    if (frame.allocationSize(planes.options) !== planes.bytes) return false;
    const core = this._core, ptr = core._au_tracker_yuv_buffer(this._h, width, height);
    if (!ptr) throw new AumotionError('OUT_OF_MEMORY', `cannot allocate the video frame buffer for ${width}x${height}: ${this._error() || 'out of WebAssembly memory'}`);
    // copyTo writes straight into WebAssembly memory (the view re-made when memory has grown or the buffer
    // moved). Nothing else runs on this core until it resolves: the pipeline awaits each frame.
    if (planes.view?.buffer !== core.HEAPU8.buffer || planes.view.byteOffset !== ptr) planes.view = core.HEAPU8.subarray(ptr, ptr + planes.bytes);
    await frame.copyTo(planes.view, planes.options);
    const rc = core._au_tracker_load_yuv(this._h, width, height, layout, matrix, frame.colorSpace.fullRange ? 1 : 0);
    if (rc < 0) throw this._fail(rc, this._error());
    this._loaded(width, height, 4);
    return true;
  }

  // The copyTo layout of a frame of this format and size, as the core lays it out (au_yuv_planes,
  // wasm/src/yuv_frame.hpp yuvPlanes), kept between frames (no per-frame allocation).
  _yuvPlanes(format, width, height) {
    const p = this._planes;
    if (p?.format === format && p.width === width && p.height === height) return p;
    const core = this._core, ptr = core._malloc(7 * 4);
    if (!ptr) throw new AumotionError('OUT_OF_MEMORY', 'out of WebAssembly memory');
    try {
      const count = core._au_yuv_planes(this._abi.yuvLayouts[format], width, height, ptr);
      if (count < 1) throw new AumotionError('INTERNAL', `the core has no plane layout for a ${width}x${height} ${format} frame`);
      const out = new Int32Array(core.HEAPU8.buffer, ptr, 7);
      const layout = Array.from({ length: count }, (_, i) => ({ offset: out[2 * i], stride: out[2 * i + 1] }));
      this._planes = { format, width, height, bytes: out[6], options: { layout }, view: null };
    } finally {
      core._free(ptr);
    }
    return this._planes;
  }

  /**
   * A copy of the RGBA frame the core holds (what the last upload or loadVideoFrame left there), in a
   * buffer reused between calls: for the face detector, which reads pixels from JavaScript.
   * @returns {Uint8Array}
   */
  loadedRgba(width, height) {
    if (this._upload(null, width, height) !== 4) throw new AumotionError('BAD_ARGUMENT', 'the loaded frame is gray, not RGBA');
    const bytes = width * height * 4, core = this._core;
    const ptr = core._au_tracker_frame_rgba(this._h, width, height); // (a frame loaded as YUV: converted whole first)
    if (!ptr) throw this._fail(-1, this._error());
    if (this._rgbaCopy?.length !== bytes) this._rgbaCopy = new Uint8Array(bytes);
    this._rgbaCopy.set(core.HEAPU8.subarray(ptr, ptr + bytes));
    return this._rgbaCopy;
  }

  // Copies the core's result into the reused frame. Allocates nothing: no subarray views, the
  // offsets are numbers read at construction, the heap is re-read (memory may have grown).
  _read(timeMs) {
    const heap = this._core.HEAPF32, base = this._resultPtr, at = this._at, f = this.frame;
    f.time = timeMs;
    f.width = this._lastWidth;
    f.height = this._lastHeight;
    f.face = heap[base + at.face] > 0;
    f.mode = this._abi.modes[heap[base + at.mode]] ?? 'none';
    f.confidence = heap[base + at.confidence];
    copyFrom(heap, base + at.box, f.box);
    copyFrom(heap, base + at.landmarks, f.landmarks);
    copyFrom(heap, base + at.quaternion, f.pose.quaternion);
    copyFrom(heap, base + at.yawPitchRoll, f.pose.yawPitchRoll);
    copyFrom(heap, base + at.translation, f.pose.translation);
    f.pose.reprojectionError = heap[base + at.reprojectionError];
    f.pose.ok = heap[base + at.poseOk] > 0;
    return f;
  }

  _error() { return readCString(this._core, this._core._au_tracker_error(this._h)); }

  /** The AumotionError for the core's return code `rc`. */
  _fail(rc, message) { return new AumotionError(this._statusCodes.get(rc) ?? 'INTERNAL', message); }
}

/** dst[i] = heap[from + i] for all of dst. */
function copyFrom(heap, from, dst) {
  for (let i = 0; i < dst.length; i++) dst[i] = heap[from + i];
}

/**
 * Creates a tracker. Models default to the ones shipped in models/; pass URLs or bytes to override.
 * @param {FaceTrackerOptions} [opts]
 * @returns {Promise<FaceTracker>}
 */
export async function createFaceTracker({ sdmModel, faceDetector, wasm, options } = {}) {
  return createFaceTrackerOn(loadCore({ wasm }), { sdmModel, faceDetector, options });
}

/**
 * A tracker on a given core module: one instantiated from another build's own aumotion_core.js and .wasm
 * (a build's .wasm only works with the .js emscripten made with it), e.g. to time two builds side by side
 * (wasm/tools/time_track.mjs). createFaceTracker() uses the package's core.
 * @param {object|Promise<object>} coreModule
 * @param {Omit<FaceTrackerOptions, 'wasm'>} [opts]
 * @returns {Promise<FaceTracker>}
 */
export async function createFaceTrackerOn(coreModule, { sdmModel, faceDetector, options } = {}) {
  const [core, sdm, det] = await Promise.all([
    coreModule,
    loadBytes(sdmModel ?? ASSET_URLS.sdmModel, 'SDM landmark model'),
    loadBytes(faceDetector ?? ASSET_URLS.faceDetector, 'face detector model'),
  ]);
  coreAbi(core); // a core of another ABI fails here, before a tracker exists
  const handle = core._au_tracker_create();
  if (!handle) throw new AumotionError('OUT_OF_MEMORY', 'out of WebAssembly memory');
  let tracker;
  try {
    tracker = new FaceTracker(core, handle);
  } catch (err) {
    core._au_tracker_destroy(handle);
    throw err;
  }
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
  if (rc !== 0) throw tracker._fail(rc, tracker._error());
}

/** Solves head pose from 68 landmarks (pixels, interleaved) against the mean face; null when it cannot (e.g. NaN/inf landmarks). */
export async function solveHeadPose(landmarks, width, height) {
  if (!landmarks || typeof landmarks.length !== 'number' || landmarks.length < 136) {
    throw new AumotionError('BAD_ARGUMENT', `solveHeadPose needs 68 landmarks (136 numbers, x and y interleaved), got ${landmarks?.length ?? landmarks}`);
  }
  const core = await loadCore();
  const { pose, poseSize } = coreAbi(core);
  const pts = core._malloc(136 * 4), out = core._malloc(poseSize * 4);
  if (!pts || !out) {
    core._free(pts);
    core._free(out);
    throw new AumotionError('OUT_OF_MEMORY', 'out of WebAssembly memory');
  }
  try {
    core.HEAPF32.set(landmarks.length === 136 ? landmarks : Array.prototype.slice.call(landmarks, 0, 136), pts >> 2); // never past the 136 floats
    if (core._au_solve_pose(pts, width, height, out) !== 0) return null;
    const o = core.HEAPF32.slice(out >> 2, (out >> 2) + poseSize);
    const field = ({ offset, length }) => o.slice(offset, offset + length);
    return { quaternion: field(pose.quaternion), yawPitchRoll: field(pose.yawPitchRoll), translation: field(pose.translation), reprojectionError: o[pose.reprojectionError.offset], ok: true };
  } finally {
    core._free(pts);
    core._free(out);
  }
}
