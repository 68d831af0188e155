// Face detector: a compact CNN (models/face_detector.onnx, trained by models/detector/train_detector.py)
// in onnxruntime-web. Frame (RGBA or RGB bytes) -> letterboxed 160x128 input -> centre heatmaps at
// strides 8/16/32 -> faces as the 68-landmark box [x, y, w, h] (what the tracker's
// fitBox(..., { prior: 'landmarks' }) expects), a score and the eye-line roll in radians.
// models/detector/detector_runtime.py is the Python twin (same resize, decode and NMS).
import * as ort from 'onnxruntime-web/wasm';
import { loadBytes } from './assets.js';
import { configureOrt, createOrtSession } from './ortSession.js';
import { coreAbi, loadCore } from './core.js';
import { AumotionError } from './aumotionError.js';

export const DETECTOR_MODEL_URL = new URL('../../models/face_detector.onnx', import.meta.url);
/** The network's largest input: the frame is scaled (aspect kept) to fit, then padded to multiples of 32. */
export const DETECTOR_INPUT = Object.freeze({ width: 160, height: 128 });
// Low on purpose: every detection is checked by the SDM fit (FaceTracker.acquire), which rejects
// non-faces; at 0.25 the raw recall is 100 % on landmarks/val (plain, dark, rolled).
export const DETECTOR_THRESHOLD = 0.25;
const STRIDES = [8, 16, 32];
// Refinement: each of the best detections is re-sampled upright (by its roll) at a canonical scale
// (its upright box side -> REFINE_FACE px in a REFINE_SIZE square, from the full-resolution frame)
// and run again: a more accurate box and roll for the SDM start. CAL: the refined box against the
// 68-point box on landmarks/train (models/detector/calibrate_refine.py): centre offset (x, y, in box
// sides, face frame), size factors (w, h).
// (64, not 96: more faces pass the SDM gate and the pass costs about half; detector_runtime.py.)
const REFINE_SIZE = 64, REFINE_FACE = 40, REFINE_TOP = 1;
// Only where it pays: a box side under REFINE_BELOW input pixels, or a roll over REFINE_ROLL radians
// (a large upright face already has the pixels; this keeps a webcam frame's detection under 3 ms).
const REFINE_BELOW = 56, REFINE_ROLL = 0.17;
const CAL = [0.0019, 0.0128, 0.9893, 0.9683];

/** An upright square box for a rolled axis-aligned box (aspect 1): W = H = side * (|cos| + |sin|). */
function uprightOf(box, roll) {
  const side = 0.5 * (box[2] + box[3]) / (Math.abs(Math.cos(roll)) + Math.abs(Math.sin(roll)));
  const cx = box[0] + box[2] / 2, cy = box[1] + box[3] / 2;
  return [cx - side / 2, cy - side / 2, side, side];
}

/** Scale and sizes for a frame: s, resized (rw, rh), padded network input (pw, ph). */
export function detectorInputSize(width, height, maxW = DETECTOR_INPUT.width, maxH = DETECTOR_INPUT.height) {
  const s = Math.min(maxW / width, maxH / height);
  const rw = Math.max(1, Math.round(width * s)), rh = Math.max(1, Math.round(height * s));
  return { s, rw, rh, pw: Math.ceil(rw / 32) * 32, ph: Math.ceil(rh / 32) * 32 };
}

/**
 * A face that fills the frame or more (a user leaning in, a profile picture with the forehead cut) is
 * larger than the faces the network proposes well: on tight crops of landmarks/val its detections land
 * on an eye. detect(..., { zoomOut: ZOOM_OUT }) sees the frame centred on a black canvas this many
 * times its size, where such a face is half the canvas (models/detector/detector_runtime.py zoomed_out;
 * the pipeline runs it when the plain pass acquires nothing, see pipeline.js).
 */
export const ZOOM_OUT = 2;

/**
 * On the first frame after reset() a fit from the plain pass scoring under this (SDM confidence) also
 * gets the zoomed-out pass, and the more confident fit is kept: on a tight crop the plain pass can fit
 * an eye that still passes the acquire gate (0.95), where the zoomed-out pass fits the face (0.998).
 * Replayed on the recorded fits of evaluate_detector.py's sets, 0.97 rescues that face and runs the
 * second pass on 1 of 224 tight crops and 13 of 1,526 expression photos (web/src/pipeline.js;
 * the Python twin is detector_runtime.CONFIDENT_FIT).
 */
export const CONFIDENT_FIT = 0.97;

/**
 * The resize of one frame size onto the network input: canvas = the frame centred on black `zoom`
 * times its size (zoom 1: the frame). Per input column i the two source taps (byte offsets xa/xb into
 * a row) and their weights wa/wb (1 - fx, fx; 0 for a tap off the frame, whose offset is clamped to a
 * real pixel); the same per input row (ya/yb, va/vb). Off-frame taps add 0, as the canvas's black does.
 */
function resizePlan(width, height, channels, zoom, maxInput) {
  const cw = width * zoom, ch = height * zoom, ox = (cw - width) >> 1, oy = (ch - height) >> 1;
  const { s, rw, rh, pw, ph } = detectorInputSize(cw, ch, maxInput.width, maxInput.height);
  const x = new Float32Array(3 * pw * ph).fill(-1);
  const plan = { s, ox, oy, rw, rh, pw, n: pw * ph, x, tensor: new ort.Tensor('float32', x, [1, 3, ph, pw]) };
  const inv = 1 / s;
  // `single`: the fraction rounded to float32 (the columns' always were, the rows' never: same inputs as before)
  const taps = (count, canvasSize, offset, frameSize, step, single) => {
    const a = new Int32Array(count), b = new Int32Array(count), wa = new Float64Array(count), wb = new Float64Array(count);
    for (let i = 0; i < count; i++) {
      const c = Math.min(Math.max((i + 0.5) * inv - 0.5, 0), canvasSize - 1), c0 = Math.floor(c);
      const f = single ? Math.fround(c - c0) : c - c0;
      const p0 = c0 - offset, p1 = Math.min(c0 + 1, canvasSize - 1) - offset;
      a[i] = Math.min(Math.max(p0, 0), frameSize - 1) * step;
      b[i] = Math.min(Math.max(p1, 0), frameSize - 1) * step;
      wa[i] = p0 >= 0 && p0 < frameSize ? 1 - f : 0;
      wb[i] = p1 >= 0 && p1 < frameSize ? f : 0;
    }
    return [a, b, wa, wb];
  };
  [plan.xa, plan.xb, plan.wa, plan.wb] = taps(rw, cw, ox, width, channels, true);
  [plan.ya, plan.yb, plan.va, plan.vb] = taps(rh, ch, oy, height, width * channels, false);
  return plan;
}

/**
 * Whether a detection can start a fit: a box of at least `minSide` px (the smallest the tracker's
 * acquire() takes, the core's `minBoxSide`; a tiny frame upsampled onto the network gives smaller ones)
 * and, from the zoomed-out pass, centred on the frame rather than on the black around it.
 */
function isStartBox([x, y, w, h], width, height, zoomOut, minSide) {
  if (!(w >= minSide && h >= minSide)) return false;
  const cx = x + w / 2, cy = y + h / 2;
  return zoomOut === 1 || (cx >= 0 && cx < width && cy >= 0 && cy < height);
}

/**
 * An acquire start on a frame from a fit on its mirror image (flipped left-right): the fit's upright
 * 68-point box and eye-line roll, mapped back (x -> width - 1 - x; the subject's outer eye corners,
 * points 36 and 45, swap). The pipeline's last try on a photo (pipeline.js _firstAcquire): the SDM fits
 * some faces only in one orientation. Python twin: detector_runtime.mirrored_start().
 * @param {ArrayLike<number>} landmarks 68 (x, y) interleaved, in the mirrored frame
 * @returns {{ upright: number[], roll: number }}
 */
export function mirroredStart(landmarks, width) {
  const n = landmarks.length >> 1, X = (k) => width - 1 - landmarks[2 * k], Y = (k) => landmarks[2 * k + 1];
  const roll = Math.atan2(Y(36) - Y(45), X(36) - X(45)), c = Math.cos(roll), s = Math.sin(roll);
  let cx = 0, cy = 0;
  for (let k = 0; k < n; k++) { cx += X(k); cy += Y(k); }
  cx /= n; cy /= n;
  let u0 = Infinity, u1 = -Infinity, v0 = Infinity, v1 = -Infinity; // the points turned upright about their mean
  for (let k = 0; k < n; k++) {
    const dx = X(k) - cx, dy = Y(k) - cy, u = c * dx + s * dy, v = -s * dx + c * dy;
    u0 = Math.min(u0, u); u1 = Math.max(u1, u); v0 = Math.min(v0, v); v1 = Math.max(v1, v);
  }
  const mu = (u0 + u1) / 2, mv = (v0 + v1) / 2, bx = cx + c * mu - s * mv, by = cy + s * mu + c * mv;
  return { upright: [bx - (u1 - u0) / 2, by - (v1 - v0) / 2, u1 - u0, v1 - v0], roll };
}

/** The frame flipped left-right into `out` (RGBA; reused when it has the frame's size, else a new buffer). */
export function mirrorFrame(pixels, width, height, out) {
  const dst = out?.length === width * height * 4 ? out : new Uint8Array(width * height * 4);
  for (let y = 0, row = 0; y < height; y++, row += 4 * width) {
    for (let x = 0, o = row, i = row + 4 * (width - 1); x < width; x++, o += 4, i -= 4) {
      dst[o] = pixels[i]; dst[o + 1] = pixels[i + 1]; dst[o + 2] = pixels[i + 2]; dst[o + 3] = pixels[i + 3];
    }
  }
  return dst;
}

function iou(a, b) {
  const iw = Math.max(0, Math.min(a[0] + a[2], b[0] + b[2]) - Math.max(a[0], b[0]));
  const ih = Math.max(0, Math.min(a[1] + a[3], b[1] + b[3]) - Math.max(a[1], b[1]));
  const inter = iw * ih;
  return inter / (a[2] * a[3] + b[2] * b[3] - inter + 1e-9);
}

/** Detections under this score are not tried by acquireStarts(): the SDM gate alone let a wristwatch through. */
export const ACQUIRE_MIN_SCORE = 0.3;

/** Rolls (radians) added to the best detection's own for the last starts: its roll estimate is off by 30-80 deg on some faces rolled 45 deg. */
export const ROLL_SWEEP = [0.6, -0.6, 0.3, -0.3, 1.0, -1.0];
/** Only a detection this sure gets the roll sweep (each failing start costs three fits). */
export const ROLL_SWEEP_MIN_SCORE = 0.5;
/**
 * Sizes of the best detection's upright box for the very last starts (same centre and roll), after the
 * roll sweep and gated like it: the refined box's side is ~13 % (sigma) off the 68-point box, and a
 * start a fifth too small or too large can fail where one of these fits (models/MODEL_CARD_detector.md).
 */
export const SCALE_SWEEP = [0.8, 0.9, 1.12, 1.25];

/**
 * SDM starts for FaceTracker.acquire(), best first (detections scoring at least ACQUIRE_MIN_SCORE): each detection's upright box and roll; for the best
 * detection also its unrefined box + roll and its axis-aligned box upright (on landmarks/val these
 * rescue profile, dark and rolled faces whose refined start fails the SDM gate), and last, when it
 * scores ROLL_SWEEP_MIN_SCORE, its box at its roll + each ROLL_SWEEP (on the rolled copies of
 * landmarks/val through the pipeline: 27 of 224 faces missed without, 15 with ±0.6; evaluate_detector.py's
 * gated recall on them 93.3 % with ±0.6, 95.1 % with all six), then its upright box scaled by each
 * SCALE_SWEEP at its roll. The tracker keeps the first start that passes, so the sweeps run only on
 * frames where every earlier start failed (no face, or a hard one); each failing start costs three fits. The Python twin is
 * models/detector/detector_runtime.py acquire_starts().
 * @param {{ upright: number[], roll: number, box: number[], score: number, refined?: boolean, first?: { box: number[], roll: number } }[]} detections
 * @returns {{ upright: number[], roll: number }[]}
 */
export function acquireStarts(detections, maxStarts = 6, minScore = ACQUIRE_MIN_SCORE, { sweeps = true } = {}) {
  const out = [];
  const ds = detections.filter((d) => d.score >= minScore);
  for (let i = 0; i < ds.length; i++) {
    const d = ds[i];
    out.push({ upright: d.upright, roll: d.roll });
    if (i === 0) {
      const f = d.first ?? d;
      if (d.refined) out.push({ upright: uprightOf(f.box, f.roll), roll: f.roll });
      out.push({ upright: f.box, roll: 0 });
    }
  }
  const starts = out.slice(0, maxStarts);
  if (sweeps && ds.length) starts.push(...sweepStarts(ds[0]));
  return starts;
}

/** The best detection's roll sweep then scale sweep (acquireStarts()), when it scores ROLL_SWEEP_MIN_SCORE. */
function sweepStarts(d) {
  if (!(d.score >= ROLL_SWEEP_MIN_SCORE)) return [];
  const starts = ROLL_SWEEP.map((dr) => ({ upright: uprightOf(d.box, d.roll + dr), roll: d.roll + dr }));
  const [x, y, w, h] = d.upright;
  for (const k of SCALE_SWEEP) starts.push({ upright: [x + (w * (1 - k)) / 2, y + (h * (1 - k)) / 2, w * k, h * k], roll: d.roll });
  return starts;
}

/**
 * The starts after a deferred refinement (detect(..., { deferRefine: true })), once the best detection's unrefined
 * starts (acquireStarts([best], ..., { sweeps: false })) failed: those acquireStarts([refined, ...others])
 * makes less those two, i.e. the refined upright box, the other detections', the sweeps around the
 * refined one. So a deferred refinement tries the same starts as refining up front, only the unrefined
 * ones first. Python twin: detector_runtime.refined_starts_owned().
 */
export function refinedStarts(refined, others = [], maxStarts = 6, minScore = ACQUIRE_MIN_SCORE) {
  const rest = others.filter((d) => d.score >= minScore).slice(0, maxStarts - (refined.refined ? 3 : 2));
  // a refinement that found nothing returns the unrefined detection, whose upright box already failed
  const head = refined.refined ? [{ upright: refined.upright, roll: refined.roll }] : [];
  return [...head, ...rest.map((d) => ({ upright: d.upright, roll: d.roll })), ...sweepStarts(refined)];
}

export class FaceDetector {
  /**
   * @param {object} session the detector's InferenceSession
   * @param {object} options `minBoxSide`: the smallest box side the tracker fits from (the core's ABI,
   *   `coreAbi(core).minBoxSide`; smaller detections are dropped before NMS, so they never suppress a box
   *   the tracker takes); `createRefineSession`: makes the session of the refinement input (default: `session`)
   */
  constructor(session, { minBoxSide, threshold = DETECTOR_THRESHOLD, maxInput = DETECTOR_INPUT, createRefineSession = null } = {}) {
    if (!(minBoxSide > 0)) throw new AumotionError('BAD_ARGUMENT', 'FaceDetector needs minBoxSide, the core\'s (coreAbi(core).minBoxSide)');
    this.minBoxSide = minBoxSide;
    this._session = session;
    // A second session of the same model for the refinement input: onnxruntime-web re-plans a session
    // whose input shape changes, so one session per shape keeps both warm. It is made when a detection
    // is first refined, not at start-up: most first frames (a face of webcam size, upright) need no
    // refinement, and creating a session is ~60 ms of the CLI's and the page's start.
    this._createRefineSession = createRefineSession;
    this._refineSession = createRefineSession ? null : session;
    this._inputName = session.inputNames[0];
    this._outputNames = session.outputNames;
    this.threshold = threshold;
    this.maxInput = { width: maxInput.width, height: maxInput.height };
    /** Input buffers and resize tables per frame size and pass (made once: a detection allocates nothing). */
    this._plans = new Map();
    /** Refine the best detections with a second, upright pass (see REFINE_SIZE). */
    this.refine = true;
    /** Milliseconds of the last detect(): preprocessing, inference and decoding. */
    this.lastMs = { prepare: 0, infer: 0, decode: 0 };
  }

  // The network input for a frame (zoomOut 1) or for the frame centred on a black canvas zoomOut times
  // its size (ZOOM_OUT). Returns the plan: its scale `s` and the frame's offset (ox, oy) on the canvas.
  _prepare(pixels, width, height, channels, zoomOut) {
    const key = `${width}x${height}x${channels}x${zoomOut}x${this.maxInput.width}x${this.maxInput.height}`;
    let plan = this._plans.get(key);
    if (!plan) {
      plan = resizePlan(width, height, channels, zoomOut, this.maxInput);
      if (this._plans.size >= 4) this._plans.delete(this._plans.keys().next().value); // bounded: sizes seen last
      this._plans.set(key, plan);
    }
    // Bilinear with the pixel-centre convention (cv2.INTER_LINEAR), RGB scaled to [-1, 1]. A tap off the
    // frame (the canvas's black) has weight 0; the padding was set to -1 when the plan was made.
    const { x, n, pw, rw, rh, xa, xb, wa, wb, ya, yb, va, vb } = plan, k = 1 / 127.5;
    for (let j = 0; j < rh; j++) {
      const r0 = ya[j], r1 = yb[j], gy = va[j], fy = vb[j];
      for (let i = 0, o = j * pw; i < rw; i++, o++) {
        const gx = wa[i], fx = wb[i], a0 = r0 + xa[i], a1 = r0 + xb[i], b0 = r1 + xa[i], b1 = r1 + xb[i];
        x[o] = ((pixels[a0] * gx + pixels[a1] * fx) * gy + (pixels[b0] * gx + pixels[b1] * fx) * fy) * k - 1;
        x[n + o] = ((pixels[a0 + 1] * gx + pixels[a1 + 1] * fx) * gy + (pixels[b0 + 1] * gx + pixels[b1 + 1] * fx) * fy) * k - 1;
        x[2 * n + o] = ((pixels[a0 + 2] * gx + pixels[a1 + 2] * fx) * gy + (pixels[b0 + 2] * gx + pixels[b1 + 2] * fx) * fy) * k - 1;
      }
    }
    return plan;
  }

  /**
   * Faces in a frame, best first.
   * @param {Uint8Array|Uint8ClampedArray} pixels RGBA (channels 4, default) or RGB (channels 3) bytes
   * @param {number} width
   * @param {number} height
   * @param {{ channels?: number, threshold?: number, maxFaces?: number, nmsIou?: number, zoomOut?: number, deferRefine?: boolean }} [options]
   *   `zoomOut`: 1 (the frame) or ZOOM_OUT (the zoomed-out pass, for a face larger than the frame);
   *   `deferRefine`: refine nothing now; a detection that needs it comes back `refinable`, for
   *   refineDetection() when the fits from its unrefined starts fail (pipeline.js detectAndAcquire)
   * @returns {Promise<{ box: number[], score: number, roll: number, upright: number[], refined: boolean, refinable: boolean }[]>} box = the
   *   68-landmark box [x, y, w, h] in frame pixels (axis-aligned); upright = the face's upright 68-landmark box, rolled
   *   by `roll` (radians, the eye line) about its centre: what FaceTracker.acquire() starts the fit from;
   *   refinable: not refined, but refineDetection() would (deferRefine)
   */
  async detect(pixels, width, height, { channels = 4, threshold = this.threshold, maxFaces = 8, nmsIou = 0.45, zoomOut = 1, deferRefine = false } = {}) {
    if (!this._session) throw new AumotionError('DISPOSED', 'the face detector was disposed');
    if (!(width > 0 && height > 0) || !Number.isInteger(width) || !Number.isInteger(height)) throw new AumotionError('BAD_ARGUMENT', `bad frame size ${width}x${height}`);
    if (channels !== 3 && channels !== 4) throw new AumotionError('BAD_ARGUMENT', `channels must be 3 or 4, got ${channels}`);
    if (zoomOut !== 1 && zoomOut !== ZOOM_OUT) throw new AumotionError('BAD_ARGUMENT', `zoomOut must be 1 or ${ZOOM_OUT}, got ${zoomOut}`);
    if (!pixels || pixels.length < width * height * channels) throw new AumotionError('BAD_ARGUMENT', `the frame needs ${width * height * channels} bytes, got ${pixels?.length}`);
    const t0 = performance.now();
    const { s, ox, oy, tensor } = this._prepare(pixels, width, height, channels, zoomOut);
    const t1 = performance.now();
    const out = await this._session.run({ [this._inputName]: tensor });
    const t2 = performance.now();
    const dets = [];
    for (let l = 0; l < STRIDES.length; l++) {
      const t = out[this._outputNames[l]];
      const [, , gh, gw] = t.dims, d = t.data, stride = STRIDES[l];
      const logitThr = Math.log(threshold / (1 - threshold));
      for (let j = 0; j < gh; j++) {
        for (let i = 0; i < gw; i++) {
          const v = d[j * gw + i];
          if (v < logitThr || !isPeak(d, gw, gh, i, j)) continue;
          const c = decodeCell(d, gw, gh, i, j, stride);
          const box = [(c.cx - c.w / 2) / s - ox, (c.cy - c.h / 2) / s - oy, c.w / s, c.h / s];
          if (!isStartBox(box, width, height, zoomOut, this.minBoxSide)) continue;
          dets.push({ box, score: 1 / (1 + Math.exp(-v)), roll: c.roll });
        }
      }
      t.dispose?.();
    }
    dets.sort((a, b) => b.score - a.score);
    const keep = [];
    for (const det of dets) {
      if (keep.every((k) => iou(k.box, det.box) < nmsIou)) keep.push(det);
      if (keep.length >= maxFaces) break;
    }
    const t3 = performance.now();
    const out2 = [];
    for (let i = 0; i < keep.length; i++) {
      const d = keep[i], side = 0.5 * (d.box[2] + d.box[3]) * s;
      const refine = i < REFINE_TOP && this.refine && (side < REFINE_BELOW || Math.abs(d.roll) > REFINE_ROLL);
      out2.push(refine && !deferRefine ? await this._refine(pixels, width, height, channels, d) : { ...d, upright: uprightOf(d.box, d.roll), refined: false, refinable: refine });
    }
    this.lastMs = { prepare: t1 - t0, infer: t2 - t1, decode: t3 - t2, refine: performance.now() - t3 };
    return out2;
  }

  /**
   * A detection refined (a second pass on it re-sampled upright at a canonical scale), for one that
   * detect(..., { deferRefine: true }) returned `refinable`: call it on the same frame.
   */
  async refineDetection(pixels, width, height, det, { channels = 4 } = {}) {
    if (!this._session) throw new AumotionError('DISPOSED', 'the face detector was disposed');
    if (!pixels || !(width > 0 && height > 0) || pixels.length < width * height * channels) throw new AumotionError('BAD_ARGUMENT', 'refineDetection needs the frame its detection came from');
    if (!(det?.box?.length >= 4 && Number.isFinite(det.roll))) throw new AumotionError('BAD_ARGUMENT', 'refineDetection needs a detection from detect() ({ box, roll, score })');
    const t0 = performance.now();
    const refined = await this._refine(pixels, width, height, channels, det);
    this.lastMs.refine = performance.now() - t0;
    return refined;
  }

  // Second pass on the detection re-sampled upright at a canonical scale (the Python twin's refine()).
  async _refine(pixels, width, height, channels, det) {
    const R = REFINE_SIZE, n = R * R;
    if (!this._rbuf) {
      this._rbuf = new Float32Array(3 * n);
      this._rtensor = new ort.Tensor('float32', this._rbuf, [1, 3, R, R]);
    }
    const up = uprightOf(det.box, det.roll);
    const cx = det.box[0] + det.box[2] / 2, cy = det.box[1] + det.box[3] / 2;
    const k = REFINE_FACE / Math.max(up[2], 1);
    const a = Math.cos(det.roll) / k, b = Math.sin(det.roll) / k;
    // crop pixel (i, j) <- frame (A (i, j) + t), pixel-index coordinates, black outside the frame
    const half = R / 2, tx = cx - 0.5 + a * (0.5 - half) - b * (0.5 - half), ty = cy - 0.5 + b * (0.5 - half) + a * (0.5 - half);
    const x = this._rbuf, inv = 1 / 127.5, stride = width * channels;
    for (let j = 0; j < R; j++) {
      for (let i = 0; i < R; i++) {
        const xs = a * i - b * j + tx, ys = b * i + a * j + ty;
        const x0 = Math.floor(xs), y0 = Math.floor(ys), fx = xs - x0, fy = ys - y0, o = j * R + i;
        if (x0 < -1 || y0 < -1 || x0 >= width || y0 >= height) { x[o] = x[n + o] = x[2 * n + o] = -1; continue; }
        const in00 = x0 >= 0 && y0 >= 0, in10 = x0 + 1 < width && y0 >= 0, in01 = x0 >= 0 && y0 + 1 < height, in11 = x0 + 1 < width && y0 + 1 < height;
        const p00 = y0 * stride + x0 * channels;
        for (let c = 0; c < 3; c++) {
          const v00 = in00 ? pixels[p00 + c] : 0, v10 = in10 ? pixels[p00 + channels + c] : 0;
          const v01 = in01 ? pixels[p00 + stride + c] : 0, v11 = in11 ? pixels[p00 + stride + channels + c] : 0;
          const top = v00 + fx * (v10 - v00), bot = v01 + fx * (v11 - v01);
          x[c * n + o] = (top + fy * (bot - top)) * inv - 1;
        }
      }
    }
    const out = await (await this._refiner()).run({ [this._inputName]: this._rtensor });
    let best = null;
    for (let l = 0; l < STRIDES.length; l++) {
      const t = out[this._outputNames[l]];
      const [, , gh, gw] = t.dims, d = t.data, stride2 = STRIDES[l], plane = gh * gw;
      for (let q = 0; q < plane; q++) {
        const v = d[q];
        if (v < -1.3862944) continue; // score < 0.2
        const j = (q / gw) | 0, i = q - j * gw;
        if (!isPeak(d, gw, gh, i, j)) continue;
        const c = decodeCell(d, gw, gh, i, j, stride2);
        if (Math.hypot(c.cx - half, c.cy - half) >= 0.35 * REFINE_FACE || (best && v <= best.v)) continue;
        best = { v, qx: c.cx, qy: c.cy, w: c.w, h: c.h, roll: c.roll };
      }
      t.dispose?.();
    }
    if (!best) return { ...det, upright: up, refined: false, refinable: false };
    // crop continuous coordinates -> frame
    const ix = best.qx - 0.5, iy = best.qy - 0.5;
    let px = a * ix - b * iy + tx + 0.5, py = b * ix + a * iy + ty + 0.5;
    const scale = Math.hypot(a, b);
    const wu = best.w * scale * CAL[2], hu = best.h * scale * CAL[3];
    const roll = det.roll + best.roll, cr = Math.cos(roll), sr = Math.sin(roll);
    px += cr * CAL[0] * wu - sr * CAL[1] * hu;
    py += sr * CAL[0] * wu + cr * CAL[1] * hu;
    const W = wu * Math.abs(cr) + hu * Math.abs(sr), H = wu * Math.abs(sr) + hu * Math.abs(cr);
    return { box: [px - W / 2, py - H / 2, W, H], score: det.score, roll, upright: [px - wu / 2, py - hu / 2, wu, hu], refined: true, refinable: false, first: { box: det.box, roll: det.roll } };
  }

  /** The refinement session, created on first use (one creation however many callers wait for it). */
  _refiner() {
    if (!this._refineSession && this._createRefineSession && this._session) {
      this._refineSession = this._createRefineSession().catch((e) => {
        this._refineSession = null; // a later detection tries again
        throw new AumotionError('MODEL', `the face detector's refinement session could not be created: ${e?.message ?? e}`);
      });
    }
    return this._refineSession ?? this._session;
  }

  async dispose() {
    const refine = this._refineSession;
    this._refineSession = null;
    const r = await Promise.resolve(refine).catch(() => null);
    if (r && r !== this._session) await r.release?.();
    await this._session?.release?.();
    this._session = null;
  }
}

/**
 * @typedef {object} FaceDetectorOptions
 * @property {string|URL|Uint8Array} [model] default: the package's models/face_detector.onnx
 * @property {number} [threads]   onnxruntime-web threads (only applied when given; the AU regressor sets the default)
 * @property {string|object} [wasmPaths] where onnxruntime-web finds its .wasm
 * @property {number} [threshold] face score threshold (default 0.25; the SDM gate in acquire() rejects non-faces)
 * @property {{width: number, height: number}} [maxInput] network input bound (default 160x128)
 * @property {object|Promise<object>} [core] the core module whose tracker acquires from these boxes (its
 *   `minBoxSide`); default: the package's (loadCore()). createAumotion passes its tracker's.
 */

/** @param {FaceDetectorOptions} [options] */
export async function createFaceDetector({ model = DETECTOR_MODEL_URL, threads, wasmPaths, threshold, maxInput, core: coreModule } = {}) {
  configureOrt({ threads, wasmPaths });
  // The core whose acquire() takes the boxes says which boxes those are.
  const [bytes, core] = await Promise.all([loadBytes(model, 'face detector model'), coreModule ?? loadCore()]); // bytes given are used as they are
  const session = await createOrtSession(bytes, 'the face detector model');
  return new FaceDetector(session, { minBoxSide: coreAbi(core).minBoxSide, threshold, maxInput, createRefineSession: () => createOrtSession(bytes, 'the face detector model') });
}

/**
 * What head cell (i, j) of one stride predicts (planes: score, centre offset x, y, log w, log h,
 * roll cos, sin): the face centre and the 68-landmark box size in network-input pixels, and the roll.
 */
function decodeCell(d, gw, gh, i, j, stride) {
  const plane = gw * gh, q = j * gw + i;
  return {
    cx: (i + 0.5 + d[plane + q]) * stride, cy: (j + 0.5 + d[2 * plane + q]) * stride,
    w: Math.exp(d[3 * plane + q]) * 4 * stride, h: Math.exp(d[4 * plane + q]) * 4 * stride,
    roll: Math.atan2(d[6 * plane + q], d[5 * plane + q]),
  };
}

/** Whether heatmap cell (i, j) of a gw x gh map is a local maximum (no 8-neighbour above it). */
function isPeak(d, gw, gh, i, j) {
  const v = d[j * gw + i];
  for (let dj = -1; dj <= 1; dj++) {
    for (let di = -1; di <= 1; di++) {
      const jj = j + dj, ii = i + di;
      if ((dj || di) && jj >= 0 && jj < gh && ii >= 0 && ii < gw && d[jj * gw + ii] > v) return false;
    }
  }
  return true;
}
