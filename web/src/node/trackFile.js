// Runs the pipeline over one image or video file and builds the `aumotion track` document.
import { AU_NAMES, pipelineFrameToJSON } from '../pipeline.js';
import { decodeFrames, probe } from './ffmpegSource.js';

export const TRACK_SCHEMA_VERSION = 1;

/**
 * @param {import('../pipeline.js').Aumotion} pipeline
 * @param {string} path
 * @param {{ onProgress?: (done: number, total: number) => void }} [opts]
 */
export async function trackFile(pipeline, path, { onProgress } = {}) {
  const info = probe(path);
  pipeline.reset(); // each input on its own: no state carried from the previous file
  const frames = [];
  let faces = 0;
  for await (const f of decodeFrames(path, info)) {
    const result = await pipeline.process(f.data, f.width, f.height, f.time);
    if (result.face) faces++;
    frames.push(pipelineFrameToJSON(result));
    onProgress?.(f.index + 1, info.frames);
  }
  return {
    schema: TRACK_SCHEMA_VERSION,
    source: { file: path.split(/[\\/]/).pop(), width: info.width, height: info.height, fps: info.fps, frames: frames.length },
    auNames: AU_NAMES,
    summary: { framesWithFace: faces },
    frames,
  };
}
