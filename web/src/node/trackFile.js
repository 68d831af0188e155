// Runs the tracker over one image or video file and builds the `aumotion track` document.
import { frameToJSON } from '../faceTracker.js';
import { decodeFrames, probe } from './ffmpegSource.js';

export const TRACK_SCHEMA_VERSION = 1;

/**
 * @param {import('../faceTracker.js').FaceTracker} tracker
 * @param {string} path
 * @param {{ onProgress?: (done: number, total: number) => void }} [opts]
 */
export async function trackFile(tracker, path, { onProgress } = {}) {
  const info = probe(path);
  tracker.reset(); // each input on its own: no state carried from the previous file
  const frames = [];
  let faces = 0;
  for await (const f of decodeFrames(path, info)) {
    const result = tracker.process(f.data, f.width, f.height, f.time);
    if (result.face) faces++;
    frames.push(frameToJSON(result, f.index));
    onProgress?.(f.index + 1, info.frames);
  }
  return {
    schema: TRACK_SCHEMA_VERSION,
    source: { file: path.split(/[\\/]/).pop(), width: info.width, height: info.height, fps: info.fps, frames: frames.length },
    summary: { framesWithFace: faces },
    frames,
  };
}
