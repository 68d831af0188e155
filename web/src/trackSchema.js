// The `aumotion track` frame schema (the file format of the CLI's and the page's .json downloads),
// one writer for every producer:
//   { index, time (s), face, confidence, box [x,y,w,h] | null, landmarks [[x,y] x 68] | null,
//     pose { quaternion, yawPitchRoll, translation } | null, aus [24] | null }
// Numbers are rounded (pixels 0.01, angles 0.01 deg, quaternion 1e-5, AUs 1e-3) to keep files small.
export const TRACK_SCHEMA_VERSION = 1;

const round = (v, d) => Math.round(v * 10 ** d) / 10 ** d;

/**
 * One frame of an `aumotion track` document.
 * @typedef {object} TrackFrame
 * @property {number} index
 * @property {number} time        seconds
 * @property {boolean} face
 * @property {number} confidence  0..1
 * @property {number[]|null} box  [x, y, w, h], pixels
 * @property {[number, number][]|null} landmarks 68 [x, y], pixels, 0-indexed, iBUG order
 * @property {{ quaternion: number[], yawPitchRoll: number[], translation: number[] }|null} pose
 * @property {number[]|null} aus 24 values 0..1 in AU_NAMES order (null without a face or without the AU stage)
 */

/**
 * The one conversion from the API's frame (ms, typed arrays) to the file format (s, rounded plain
 * arrays). Frames without the AU stage get `aus: null`.
 * @param {import('./aumotionFrame.js').AumotionFrame} f
 * @returns {TrackFrame}
 */
export function toTrackFrame(f) {
  const out = { index: f.index, time: round(f.time / 1000, 4), face: f.face, confidence: round(f.confidence, 3) };
  if (!f.face) return { ...out, box: null, landmarks: null, pose: null, aus: null };
  out.box = Array.from(f.box, (v) => round(v, 2));
  out.landmarks = [];
  for (let i = 0; i < 68; i++) out.landmarks.push([round(f.landmarks[2 * i], 2), round(f.landmarks[2 * i + 1], 2)]);
  const p = f.pose;
  out.pose = p.ok
    ? { quaternion: Array.from(p.quaternion, (v) => round(v, 5)), yawPitchRoll: Array.from(p.yawPitchRoll, (v) => round(v, 2)), translation: Array.from(p.translation, (v) => round(v, 1)) }
    : null;
  out.aus = f.aus ? Array.from(f.aus, (v) => round(v, 3)) : null;
  return out;
}
