// A processed video, kept compact: one row of typed arrays per frame (about 0.7 kB a frame, so a
// 10-minute 30 fps clip is ~13 MB), instead of one JS object tree per frame. It turns back into
// `aumotion track` frames (the JSON schema) one at a time, for the exporters.
import { AU_COUNT, AU_NAMES } from './auNames.js';
import { TRACK_SCHEMA_VERSION, toTrackFrame } from './trackSchema.js';

const ROW = { face: 0, confidence: 1, box: 3, aus: 7, quaternion: 31, yawPitchRoll: 35, translation: 38, poseOk: 41, hasAus: 42, landmarks: 43 };
const ROW_SIZE = ROW.landmarks + 136;

/** The longest live take: an hour at 30 fps (~80 MB of rows), so a forgotten Record button cannot
 * take the tab's memory; the element stops the take there and keeps it. */
export const MAX_TAKE_FRAMES = 30 * 60 * 60;

export class TrackRecording {
  /**
   * @param {{ file?: string, width: number, height: number, fps: number, frames?: number }} source
   * @param {{ maxFrames?: number }} [opts] push() refuses frames beyond `maxFrames`
   */
  constructor(source, { maxFrames = Infinity } = {}) {
    this.source = { ...source };
    this.maxFrames = maxFrames;
    this.length = 0;
    this._rows = new Float32Array(ROW_SIZE * 256);
    this._times = new Float64Array(256); // ms; float32 would round an hour's times by up to 0.1 ms
  }

  /**
   * Appends one frame (e.g. the reused object from Aumotion.process); false (nothing kept) when full.
   * @param {import('./aumotionFrame.js').AumotionFrame} frame
   * @param {number} [timeMs] the frame's time in the recording (default `frame.time`; a take counts from its first frame)
   * @returns {boolean}
   */
  push(frame, timeMs = frame.time) {
    if (this.length >= this.maxFrames) return false;
    if (this.length === this._times.length) {
      const rows = new Float32Array(this._rows.length * 2), times = new Float64Array(this._times.length * 2);
      rows.set(this._rows);
      times.set(this._times);
      this._rows = rows;
      this._times = times;
    }
    const r = this._rows.subarray(this.length * ROW_SIZE, (this.length + 1) * ROW_SIZE);
    r.fill(0);
    r[ROW.face] = frame.face ? 1 : 0;
    r[ROW.confidence] = frame.confidence;
    this._times[this.length] = timeMs;
    if (frame.face) {
      r.set(frame.box, ROW.box);
      r.set(frame.landmarks, ROW.landmarks);
      r.set(frame.pose.quaternion, ROW.quaternion);
      r.set(frame.pose.yawPitchRoll, ROW.yawPitchRoll);
      r.set(frame.pose.translation, ROW.translation);
      r[ROW.poseOk] = frame.pose.ok ? 1 : 0;
      if (frame.aus) { r.set(frame.aus, ROW.aus); r[ROW.hasAus] = 1; }
    }
    this.length++;
    return true;
  }

  /** Frame `i`'s time, ms. */
  timeAt(i) { return this._times[i]; }

  /** Bytes held (rows and times): what a long take costs. */
  get byteLength() { return this._rows.byteLength + this._times.byteLength; }

  /**
   * What processVideo() and stopRecording() resolve: { cancelled: false, source, frames, seconds, curves }.
   * @param {number} seconds the processing (video) or recording (take) time
   */
  result(seconds) {
    return { cancelled: false, source: { ...this.source, frames: this.length }, frames: this.length, seconds, curves: this.curves() };
  }

  /** Frame `i` in the `aumotion track` JSON schema. */
  frame(i) {
    const r = this._rows.subarray(i * ROW_SIZE, (i + 1) * ROW_SIZE);
    return toTrackFrame({
      index: i, time: this._times[i], face: r[ROW.face] > 0, confidence: r[ROW.confidence],
      box: r.subarray(ROW.box, ROW.box + 4), landmarks: r.subarray(ROW.landmarks, ROW.landmarks + 136),
      pose: { quaternion: r.subarray(ROW.quaternion, ROW.quaternion + 4), yawPitchRoll: r.subarray(ROW.yawPitchRoll, ROW.yawPitchRoll + 3), translation: r.subarray(ROW.translation, ROW.translation + 3), ok: r[ROW.poseOk] > 0 },
      aus: r[ROW.hasAus] > 0 ? r.subarray(ROW.aus, ROW.aus + AU_COUNT) : null,
    });
  }

  /** All frames in order (JSON schema), made one at a time. */
  *frames() {
    for (let i = 0; i < this.length; i++) yield this.frame(i);
  }

  /**
   * Compact curves for plots and playback: aus (n x 24), yawPitchRoll (n x 3), quaternion (n x 4),
   * face (n: a face with AUs), pose (n: a solved head pose), time ms (n).
   */
  curves() {
    const n = this.length;
    const out = { aus: new Float32Array(n * AU_COUNT), yawPitchRoll: new Float32Array(n * 3), quaternion: new Float32Array(n * 4), face: new Uint8Array(n), pose: new Uint8Array(n), time: this._times.slice(0, n) };
    for (let i = 0; i < n; i++) {
      const r = this._rows.subarray(i * ROW_SIZE, (i + 1) * ROW_SIZE);
      out.face[i] = r[ROW.face] > 0 && r[ROW.hasAus] > 0 ? 1 : 0;
      out.pose[i] = r[ROW.face] > 0 && r[ROW.poseOk] > 0 ? 1 : 0;
      out.aus.set(r.subarray(ROW.aus, ROW.aus + AU_COUNT), i * AU_COUNT);
      out.yawPitchRoll.set(r.subarray(ROW.yawPitchRoll, ROW.yawPitchRoll + 3), i * 3);
      out.quaternion.set(r[ROW.poseOk] > 0 ? r.subarray(ROW.quaternion, ROW.quaternion + 4) : [0, 0, 0, 1], i * 4);
    }
    return out;
  }

  /** The `aumotion track` document as string chunks (so a long video never builds one huge string). */
  *jsonChunks() {
    let faces = 0;
    for (let i = 0; i < this.length; i++) faces += this._rows[i * ROW_SIZE + ROW.face] > 0 ? 1 : 0;
    const head = { schema: TRACK_SCHEMA_VERSION, source: { ...this.source, frames: this.length }, auNames: AU_NAMES, summary: { framesWithFace: faces } };
    yield JSON.stringify(head).slice(0, -1) + ',"frames":[';
    for (let i = 0; i < this.length; i++) yield (i ? ',' : '') + JSON.stringify(this.frame(i));
    yield ']}';
  }
}
