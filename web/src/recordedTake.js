// A take: the recorded AU and head-pose curves of a run of frames, and their gap-filled playback
// on the avatar (the same gap rule as the .glb export, faceGaps.js: a frame without AUs or without
// a solved pose holds, then eases, that part). A take is built from curves in the layout of
// TrackRecording.curves(): today those of a processed video (the worker's VideoResult); a live
// take gives the same curves from a TrackRecording that the camera's frames are pushed into.
//
//   const take = new RecordedTake(await pipeline.processVideo(file));
//   const i = take.frameAt(videoElement.currentTime * 1000);
//   const { aus, quaternion } = take.poseAt(i);  // for rig.apply(aus, { quaternion })
import { fillFaceGaps } from './faceGaps.js';
import { AU_COUNT } from './auNames.js';

/**
 * The curves a take is made of (n frames): aus n x 24, yawPitchRoll n x 3, quaternion n x 4,
 * face n (1: a face with AUs), pose n (1: a solved head pose), time n (ms, increasing).
 * @typedef {{ aus: Float32Array, yawPitchRoll: Float32Array, quaternion: Float32Array, face: Uint8Array, pose: Uint8Array, time: Float64Array|Float32Array }} TakeCurves
 */

export class RecordedTake {
  /**
   * @param {{ curves: TakeCurves, source?: { file?: string, width?: number, height?: number, fps?: number, frames?: number }, frames?: number }} recording
   *   a VideoResult (not cancelled) or any { curves, source }; all its fields are kept on the take
   */
  constructor(recording) {
    Object.assign(this, recording);
    /** @type {TakeCurves} */
    this.curves = recording.curves;
    /** What was recorded (a video: its file name, size and fps); {} when unknown. */
    this.source = recording.source ?? {};
    /** Frames in the take. */
    this.frames = recording.frames ?? recording.curves.time.length;
    /** The playback, per frame: { times (ms), aus, quaternions, noFace } (fillFaceGaps). */
    this.filled = fillCurves(this.curves, this.frames, this.source.fps);
  }

  /** Whether any frame has a face with AUs. */
  get hasFace() { return this.curves.face.some(Boolean); }

  /**
   * The frame shown at `timeMs`: the nearest frame start at or before it (-1: an empty take).
   * @param {number} timeMs
   * @returns {number}
   */
  frameAt(timeMs) {
    const t = this.curves.time;
    if (!t.length) return -1;
    let lo = 0, hi = t.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (t[mid] <= timeMs + 0.5) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  /**
   * The gap-filled pose of frame `i` (clamped to the take), in the subject's frame; null for an empty take.
   * @param {number} i
   * @returns {{ aus: Float32Array, quaternion: Float32Array }|null}
   */
  poseAt(i) {
    const f = this.filled;
    if (!f.aus.length) return null;
    const k = Math.max(0, Math.min(f.aus.length - 1, i));
    return { aus: f.aus[k], quaternion: f.quaternions[k] };
  }
}

/** The curves as `aumotion track` frames (time in s, as fillFaceGaps reads them), gap-filled. */
function fillCurves(curves, frames, fps) {
  const light = [];
  for (let i = 0; i < frames; i++) {
    const face = curves.face[i] === 1;
    light.push({ time: curves.time[i] / 1000, face: face || curves.pose[i] === 1, aus: face ? curves.aus.subarray(i * AU_COUNT, (i + 1) * AU_COUNT) : null, pose: curves.pose[i] ? { quaternion: curves.quaternion.subarray(i * 4, i * 4 + 4) } : null });
  }
  return fillFaceGaps(light, { fps });
}
