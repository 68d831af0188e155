// The aumotion pipeline, one object for the page, the widget, the CLI and the tests:
// frame -> SDM tracker + EPnP (WASM); when no face is tracked, the CNN face detector (ONNX,
// faceDetector.js) and an acquire from its boxes -> aligned crop (WASM) -> AU regressor (ONNX).
//
//   const aumotion = await createAumotion();
//   const frame = await aumotion.process(rgba, width, height, timeMs);
//   // an AumotionFrame (aumotionFrame.js), the same object every call: copyFrame() what you keep
import { createFaceTrackerOn } from './faceTracker.js';
import { loadCore } from './core.js';
import { createAuRegressor, AU_INPUT_SIZE } from './auRegressor.js';
import { createFaceDetector, acquireStarts, refinedStarts, mirroredStart, mirrorFrame, ACQUIRE_MIN_SCORE, ZOOM_OUT, CONFIDENT_FIT } from './faceDetector.js';
import { AuSmoother } from './auFilter.js';
import { PixelReader } from './pixelReader.js';

/**
 * Options of createAumotion().
 * @typedef {object} AumotionOptions
 * @property {import('./faceTracker.js').FaceTrackerOptions} [tracker] models, WASM and thresholds of the tracker
 * @property {import('./auRegressor.js').AuRegressorOptions|false} [au] the AU model; `false`: landmarks and pose only
 * @property {{ minCutoff?: number, beta?: number }|false} [smoothing] the AU 1€ filter; `false`: raw model output
 * @property {import('./faceDetector.js').FaceDetectorOptions|false} [detector] the CNN face detector (default);
 *   `false`: the core's Haar cascade (also used for gray frames)
 */

export class Aumotion {
  /**
   * @param {import('./faceTracker.js').FaceTracker} tracker
   * @param {import('./auRegressor.js').AuRegressor|null} regressor
   * @param {AuSmoother|null} [smoother]
   * @param {import('./faceDetector.js').FaceDetector|null} [detector]
   */
  constructor(tracker, regressor, smoother = null, detector = null) {
    this.tracker = tracker;
    this.regressor = regressor;
    this.smoother = smoother;
    this.detector = detector;
    this._startSequence();
  }

  // A sequence starts (a new pipeline, reset()): no detection yet, so the first one may take both
  // passes (_fresh, see _firstAcquire); _zoomOut is the pass the next frame without a face takes.
  _startSequence() {
    this._fresh = true;
    this._zoomOut = 1;
  }

  /**
   * Processes one frame: the tracker's frame object with `aus` (or null) and `ms` filled in.
   * @param {Uint8Array|Uint8ClampedArray|ImageData|null} pixels RGBA (width*height*4) or gray (width*height) bytes;
   *   null: the frame the tracker already holds (processVideoFrame)
   * @param {number} width
   * @param {number} height
   * @param {number} [timeMs] the frame's timestamp (ms; the AU filter needs increasing times)
   * @returns {Promise<import('./aumotionFrame.js').AumotionFrame>} the same object every call: copy what you keep
   */
  async process(pixels, width, height, timeMs = 0) {
    const t0 = performance.now();
    const data = pixels?.data instanceof Uint8ClampedArray ? pixels.data : pixels;
    let frame, detectMs = 0;
    if (this.detector && (data == null ? this.tracker.loadedChannels(width, height) === 4 : data.length === width * height * 4)) {
      // Track; when nothing is tracked (first frame, after a loss) one detection, then acquire
      // from its boxes on this same frame and keep tracking.
      frame = this.tracker.track(data, width, height, timeMs);
      if (!frame.face) {
        const td = performance.now();
        // (a frame loaded by loadVideoFrame is only in the core: the detector reads a copy)
        frame = await this._findFace(frame, data ?? this.tracker.loadedRgba(width, height), width, height, timeMs);
        detectMs = performance.now() - td;
      }
    } else {
      frame = this.tracker.process(pixels, width, height, timeMs);
    }
    const t1 = performance.now();
    frame.aus = null;
    if (frame.face && this.regressor) {
      const crop = this.tracker.crop(this.regressor.size ?? AU_INPUT_SIZE);
      if (crop) frame.aus = await this.regressor.run(crop);
      if (frame.aus && this.smoother) frame.aus = this.smoother.filter(frame.aus, timeMs);
    } else {
      this.smoother?.reset(); // a face that comes back starts without stale history
    }
    frame.ms.track = t1 - t0;
    frame.ms.detect = detectMs;
    frame.ms.au = performance.now() - t1;
    return frame;
  }

  /**
   * process() for a decoded video frame (a WebCodecs VideoFrame or a mediabunny VideoSample) or anything
   * else a canvas draws (an ImageBitmap); the caller closes it. The core reads a video frame in the
   * decoder's own layout where it can (faceTracker.js loadVideoFrame); otherwise its RGBA bytes are read
   * (pixelReader.js readFrame: copyTo, else the canvas). The same frame object as process().
   */
  async processVideoFrame(videoFrame, width, height, timeMs = 0) {
    if (await this.tracker.loadVideoFrame(videoFrame, width, height)) return this.process(null, width, height, timeMs);
    this._reader ??= new PixelReader();
    const pixels = await this._reader.readFrame(videoFrame, width, height);
    return this.process(pixels.data, width, height, timeMs);
  }

  // The detector's two passes (faceDetector.js ZOOM_OUT): the plain one, and the zoomed-out one for a
  // face larger than the frame. Later frames without a face alternate between them, so each costs one
  // detection and a face that fills the frame is found within two frames.
  async _findFace(frame, data, width, height, timeMs) {
    if (this._fresh) return this._firstAcquire(frame, data, width, height, timeMs);
    const zoomOut = this._zoomOut;
    frame = (await this._acquirePass(data, width, height, zoomOut, timeMs, true)).frame ?? frame;
    this._zoomOut = frame.face || zoomOut !== 1 ? 1 : ZOOM_OUT;
    return frame;
  }

  // The first detection after reset() (a photo is one frame): the plain pass, then the zoomed-out one
  // when the plain one acquires nothing or only a fit under CONFIDENT_FIT; the more confident fit is kept.
  async _firstAcquire(frame, data, width, height, timeMs) {
    this._fresh = false;
    this._zoomOut = 1;
    const plain = await this._acquirePass(data, width, height, 1, timeMs);
    frame = plain.frame ?? frame;
    if (frame.face && frame.confidence >= CONFIDENT_FIT) return frame;
    const plainConfidence = frame.face ? frame.confidence : -Infinity;
    const zoomed = await this._acquirePass(data, width, height, ZOOM_OUT, timeMs);
    // (the tracker's frame is one object: it now holds the zoomed-out pass's fit, if any)
    if (zoomed.frame?.face && zoomed.frame.confidence > plainConfidence) return zoomed.frame;
    if (plainConfidence === -Infinity) return this._mirroredAcquire(data, width, height, timeMs); // neither pass acquired
    if (!zoomed.frame) return frame; // nothing detected: the tracker still holds the plain pass's fit
    // the plain pass's fit was the better one: fit it again (the same starts on the same frame give the same fit)
    return this.tracker.acquire(null, width, height, plain.starts, timeMs);
  }

  // A photo on which neither pass acquires a face, last: the SDM fits some faces only in one orientation,
  // so the same two passes run on the frame flipped left-right, and a fit there starts one more fit on
  // the frame itself (faceDetector.js mirroredStart). On landmarks/val's rolled and small-face copies this
  // acquires one face each that nothing else does, and no face-free frame (evaluate_detector.py).
  async _mirroredAcquire(data, width, height, timeMs) {
    const mirrored = this._mirrorBuffer = mirrorFrame(data, width, height, this._mirrorBuffer);
    let found = null;
    for (const zoomOut of [1, ZOOM_OUT]) {
      const pass = await detectAndAcquire(this.detector, this.tracker, mirrored, width, height, { zoomOut, timeMs, pixels: mirrored });
      if (pass.frame?.face) { found = mirroredStart(pass.frame.landmarks, width); break; }
    }
    // (either way the tracker must hold the frame itself again, not its mirror image)
    return this.tracker.acquire(data, width, height, found ? [found] : [], timeMs);
  }

  // deferRefine on re-acquisition only: a photo is one frame and gets the best first fit; in a video the
  // tracked frames that follow correct it (see detectAndAcquire)
  _acquirePass(data, width, height, zoomOut, timeMs, deferRefine = false) {
    return detectAndAcquire(this.detector, this.tracker, data, width, height, { zoomOut, timeMs, deferRefine });
  }

  /** A new sequence (another video): forgets the tracked face and restarts frame indices. */
  reset() {
    this.tracker.reset();
    this.smoother?.reset();
    this._startSequence();
  }

  /**
   * Changes the AU 1€ filter ({ minCutoff, beta }) or turns it off (`false`); history restarts.
   * @param {{ minCutoff?: number, beta?: number }|false} [smoothing]
   */
  setSmoothing(smoothing) {
    this.smoother = smoothing === false || !this.regressor ? null : new AuSmoother(smoothing ?? {});
  }

  async dispose() {
    this.tracker.dispose();
    await this.regressor?.dispose();
    await this.detector?.dispose();
  }
}

/**
 * One detector pass and an acquire from its starts, on the frame the tracker just saw (track() found no
 * face): what the pipeline does on a frame without a tracked face (and the bench times). `deferRefine`
 * (re-acquisition in a video): the best detection is refined only when the fits from its unrefined
 * starts fail, so most such frames cost one network run (a webcam-sized face: about 1 ms less, 2.3-2.9
 * instead of 3.3-4.2 ms in Chromium, models/MODEL_CARD_detector.md); the starts are those of refining up front, the best
 * detection's unrefined ones moved first: the same SDM-gated recall and false positives on every set of
 * evaluate_detector.py. It costs the first fit a little accuracy on small faces (mean NME on landmarks/val
 * at 10 % of a 640x480 frame's height 3.69 -> 4.06 %, at 15 % 3.54 -> 3.67 %, at 30 % 3.50 -> 3.52 %),
 * which the tracked frames after it correct; the first frame after reset() (a photo) refines up front.
 * @param {import('./faceDetector.js').FaceDetector} detector
 * @param {import('./faceTracker.js').FaceTracker} tracker
 * @param {Uint8Array|Uint8ClampedArray} data RGBA bytes
 * @param {{ zoomOut?: number, timeMs?: number, deferRefine?: boolean, pixels?: Uint8Array|null }} [options] `pixels`:
 *   the frame for the tracker when it has not just seen `data` (null: the frame track() uploaded)
 * @returns {Promise<{ frame: import('./aumotionFrame.js').AumotionFrame|null, starts: object[] }>} frame: the
 *   acquired frame, or null when the pass detected nothing (the tracker is left as it was); starts: those of
 *   the last acquire (the same starts on the same frame give the same fit)
 */
export async function detectAndAcquire(detector, tracker, data, width, height, { zoomOut = 1, timeMs = 0, deferRefine = false, pixels = null } = {}) {
  const faces = await detector.detect(data, width, height, { zoomOut, deferRefine });
  if (!faces.length) return { frame: null, starts: [] };
  const [best, ...others] = faces;
  if (!(best.refinable && best.score >= ACQUIRE_MIN_SCORE)) {
    const starts = acquireStarts(faces);
    return { frame: tracker.acquire(pixels, width, height, starts, timeMs), starts };
  }
  let starts = acquireStarts([best], undefined, undefined, { sweeps: false }); // its unrefined starts first
  const frame = tracker.acquire(pixels, width, height, starts, timeMs);
  if (frame.face) return { frame, starts };
  starts = refinedStarts(await detector.refineDetection(data, width, height, best), others);
  return { frame: tracker.acquire(null, width, height, starts, timeMs), starts };
}

/**
 * @param {AumotionOptions} [opts] options for createFaceTracker and createAuRegressor (`au: false`
 *   runs landmarks and pose only), and the AU 1€ filter ({ minCutoff, beta }; `false` = raw model output).
 * @returns {Promise<Aumotion>}
 */
export async function createAumotion({ tracker = {}, au = {}, smoothing = {}, detector = {} } = {}) {
  // All three load at once (cold start). createAuRegressor() sets onnxruntime-web's thread count
  // before its first await, so the detector, started after it in this same tick, shares that setting.
  // The detector reads which boxes acquire() takes from the tracker's own core (tracker.wasm, or the
  // package's), not from another one.
  const { wasm, ...trackerOptions } = tracker;
  const core = loadCore({ wasm });
  const regressor = au === false ? null : createAuRegressor(au);
  const cnn = detector === false ? null : createFaceDetector({ threads: au === false ? 1 : undefined, ...detector, core });
  const [t, r, d] = await Promise.allSettled([createFaceTrackerOn(core, trackerOptions), regressor, cnn]);
  const failed = [t, r, d].find((x) => x.status === 'rejected');
  if (failed) {
    // Free what loaded: a retry after a failed model download must not leak a tracker.
    if (t.status === 'fulfilled') t.value.dispose();
    if (r.status === 'fulfilled') await r.value?.dispose();
    if (d.status === 'fulfilled') await d.value?.dispose();
    throw failed.reason;
  }
  return new Aumotion(t.value, r.value, smoothing === false || au === false ? null : new AuSmoother(smoothing), d.value);
}
