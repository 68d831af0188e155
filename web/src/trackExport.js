// The `aumotion track` document (JSON) and its CSV table, for the CLI and the page's downloads.
//
//   const doc = trackDocument({ file, width, height, fps }, jsonFrames);
//   trackToJson(doc); trackToCsv(doc);
import { AU_NAMES } from './auNames.js';
import { TRACK_SCHEMA_VERSION } from './trackSchema.js';
import { AumotionError } from './aumotionError.js';

export { TRACK_SCHEMA_VERSION };

/**
 * The track document: { schema, source: { file, width, height, fps, frames }, auNames, summary, frames }.
 * @param {{ file: string, width: number, height: number, fps: number }} source
 * @param {import('./trackSchema.js').TrackFrame[]} frames toTrackFrame() frames
 */
export function trackDocument({ file, width, height, fps }, frames) {
  return {
    schema: TRACK_SCHEMA_VERSION,
    source: { file, width, height, fps, frames: frames.length },
    auNames: AU_NAMES,
    summary: { framesWithFace: frames.filter((f) => f.face).length },
    frames,
  };
}

export function trackToJson(doc) {
  return JSON.stringify(doc);
}

/** Parses and checks a track document (JSON text or object); throws an AumotionError NOT_TRACK naming what is wrong. */
export function parseTrackDocument(input) {
  let doc = input;
  if (typeof input === 'string') {
    try {
      doc = JSON.parse(input);
    } catch (err) {
      throw new AumotionError('NOT_TRACK', `not a track JSON file (${err.message})`);
    }
  }
  if (!doc || doc.schema !== TRACK_SCHEMA_VERSION || !Array.isArray(doc.frames)) throw new AumotionError('NOT_TRACK', `not an aumotion track document (schema ${TRACK_SCHEMA_VERSION} with frames)`);
  if (doc.auNames && doc.auNames.join() !== AU_NAMES.join()) throw new AumotionError('NOT_TRACK', 'the track document lists other action units than this version of aumotion');
  return doc;
}

export const CSV_HEADER = ['index', 'time_s', 'face', ...AU_NAMES, 'yaw', 'pitch', 'roll'];

/** Fixed decimals without a negative zero ('-0.000' -> '0.000'). */
function fixed(v, digits) {
  const s = Number(v).toFixed(digits);
  return /^-0\.?0*$/.test(s) ? s.slice(1) : s;
}

/**
 * One row per frame: `index,time_s,face,<24 AU ids>,yaw,pitch,roll` (face 1/0; time 4 decimals,
 * AUs 3, angles in degrees 2; AU and angle cells empty when the frame has no face or no pose).
 * @param {{ frames: Iterable<object> }} doc a track document (`frames` may be any iterable)
 */
export function trackToCsv(doc) {
  const rows = [CSV_HEADER.join(',')];
  for (const f of doc.frames) {
    const aus = f.face && f.aus ? f.aus.map((v) => fixed(v, 3)) : AU_NAMES.map(() => '');
    const ypr = f.face && f.pose ? f.pose.yawPitchRoll.map((v) => fixed(v, 2)) : ['', '', ''];
    rows.push([f.index, fixed(f.time, 4), f.face ? 1 : 0, ...aus, ...ypr].join(','));
  }
  return rows.join('\n') + '\n';
}
