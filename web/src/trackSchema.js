// The `aumotion track` frame schema, one writer for every producer (the CLI, the page's downloads,
// the widget's `frame` event):
//   { index, time (s), face, confidence, box [x,y,w,h] | null, landmarks [[x,y] x 68] | null,
//     pose { quaternion, yawPitchRoll, translation } | null, aus [24] | null }
// Numbers are rounded (pixels 0.01, angles 0.01 deg, quaternion 1e-5, AUs 1e-3) to keep files small.
export const TRACK_SCHEMA_VERSION = 1;

const round = (v, d) => Math.round(v * 10 ** d) / 10 ** d;

/**
 * One frame of an `aumotion track` document (and the detail of <aumotion-avatar>'s `frame` event).
 * @typedef {object} TrackFrame
 * @property {number} index
 * @property {number} time        seconds
 * @property {boolean} face
 * @property {number} confidence  0..1
 * @property {number[]|null} box  [x, y, w, h], pixels
 * @property {[number, number][]|null} landmarks 68 [x, y], pixels, 0-indexed, iBUG order
 * @property {{ quaternion: number[], yawPitchRoll: number[], translation: number[] }|null} pose
 * @property {number[]|null} [aus] 24 values 0..1 in AU_NAMES order (absent from tracker-only frames)
 */

/**
 * @param {number} index
 * @param {{ time: number, face: boolean, confidence: number, box: ArrayLike<number>, landmarks: ArrayLike<number>,
 *   pose: { quaternion: ArrayLike<number>, yawPitchRoll: ArrayLike<number>, translation: ArrayLike<number>, ok: boolean },
 *   aus?: ArrayLike<number>|null }} f  time in ms; landmarks interleaved x, y
 * @param {{ withAus?: boolean }} [opts] withAus: add the `aus` field (the tracker alone has none)
 * @returns {TrackFrame}
 */
export function trackFrameJSON(index, f, { withAus = true } = {}) {
  const out = { index, time: round(f.time / 1000, 4), face: f.face, confidence: round(f.confidence, 3) };
  if (!f.face) return withAus ? { ...out, box: null, landmarks: null, pose: null, aus: null } : { ...out, box: null, landmarks: null, pose: null };
  out.box = Array.from(f.box, (v) => round(v, 2));
  out.landmarks = [];
  for (let i = 0; i < 68; i++) out.landmarks.push([round(f.landmarks[2 * i], 2), round(f.landmarks[2 * i + 1], 2)]);
  const p = f.pose;
  out.pose = p.ok
    ? { quaternion: Array.from(p.quaternion, (v) => round(v, 5)), yawPitchRoll: Array.from(p.yawPitchRoll, (v) => round(v, 2)), translation: Array.from(p.translation, (v) => round(v, 1)) }
    : null;
  if (withAus) out.aus = f.aus ? Array.from(f.aus, (v) => round(v, 3)) : null;
  return out;
}
