// The one frame shape of the API: what the tracker, the pipeline, the worker and the element's
// `frame` event give. The tracker fills one object in place every frame (nothing allocated per
// frame); the worker and the element hand out copies (copyFrame) of the same shape. Times are
// milliseconds everywhere in the API; only the `aumotion track` file format (trackSchema.js) says
// seconds, and toTrackFrame() is the one conversion to it.

/**
 * @typedef {object} HeadPose
 * @property {Float32Array} quaternion   [x, y, z, w], three.js convention (+x right, +y up, +z to the viewer)
 * @property {Float32Array} yawPitchRoll degrees: yaw > 0 subject turns to their left, pitch > 0 looks up, roll > 0 counter-clockwise as seen
 * @property {Float32Array} translation  millimetres in the three.js camera frame (z < 0 in front of the camera)
 * @property {number} reprojectionError  RMS pixels
 * @property {boolean} ok                false: not solved (no face, or EPnP failed); the arrays then mean nothing
 */

/**
 * One processed frame.
 * @typedef {object} AumotionFrame
 * @property {number} index      0-based, frames since the last reset()
 * @property {number} time       the caller's timestamp, ms
 * @property {boolean} face
 * @property {'none'|'detected'|'tracked'} mode
 * @property {number} confidence 0..1
 * @property {Float32Array} box        [x, y, w, h] of the landmarks, pixels (meaningless without a face)
 * @property {Float32Array} landmarks  68 x (x, y) interleaved, pixels, 0-indexed, iBUG order
 * @property {HeadPose} pose           always present; `pose.ok` says whether it was solved
 * @property {Float32Array|null} aus   24 values 0..1 in AU_NAMES order; null without a face or without the AU stage
 * @property {{ track: number, au: number, detect: number }} ms per-stage milliseconds of this frame (`detect`: the CNN face detector, part of `track`; 0 when it did not run)
 * @property {number} width      frame size, pixels
 * @property {number} height
 */

/** A new frame with no face (the tracker's reused object, or a copy's target). @returns {AumotionFrame} */
export function createFrame() {
  return {
    index: -1, time: 0, face: false, mode: 'none', confidence: 0,
    box: new Float32Array(4), landmarks: new Float32Array(136),
    pose: { quaternion: new Float32Array([0, 0, 0, 1]), yawPitchRoll: new Float32Array(3), translation: new Float32Array(3), reprojectionError: 0, ok: false },
    aus: null, ms: { track: 0, au: 0, detect: 0 }, width: 0, height: 0,
  };
}

/**
 * A copy that owns its arrays (structured-clone safe: it crosses the worker boundary as is).
 * @param {AumotionFrame} f
 * @returns {AumotionFrame}
 */
export function copyFrame(f) {
  return {
    index: f.index, time: f.time, face: f.face, mode: f.mode, confidence: f.confidence,
    box: Float32Array.from(f.box), landmarks: Float32Array.from(f.landmarks),
    pose: { quaternion: Float32Array.from(f.pose.quaternion), yawPitchRoll: Float32Array.from(f.pose.yawPitchRoll), translation: Float32Array.from(f.pose.translation), reprojectionError: f.pose.reprojectionError, ok: f.pose.ok },
    aus: f.aus ? Float32Array.from(f.aus) : null, ms: { track: f.ms.track, au: f.ms.au, detect: f.ms.detect ?? 0 }, width: f.width, height: f.height,
  };
}
