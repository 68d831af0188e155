// Runs the pipeline over one image or video file and builds the `aumotion track` document.
import { toTrackFrame } from '../trackSchema.js';
import { TRACK_SCHEMA_VERSION, trackDocument } from '../trackExport.js';
import { decodeFrames, probeAsync } from './ffmpegSource.js';

export { TRACK_SCHEMA_VERSION };

/**
 * probeAsync(path) started now, for a trackFile() call later (e.g. after the pipeline has loaded):
 * its failure is reported by that call, so it must not count as an unhandled rejection meanwhile.
 */
export function startProbe(path) {
  const info = probeAsync(path);
  info.catch(() => {});
  return info;
}

/**
 * @param {import('../pipeline.js').Aumotion} pipeline
 * @param {string} path
 * @param {{ onProgress?: (done: number, total: number) => void, info?: Promise<object> }} [opts] `info`:
 *   startProbe(path), called while the pipeline loaded
 */
export async function trackFile(pipeline, path, { onProgress, info: probing } = {}) {
  const info = await (probing ?? probeAsync(path));
  pipeline.reset(); // each input on its own: no state carried from the previous file
  const frames = [];
  for await (const f of decodeFrames(path, info)) {
    frames.push(toTrackFrame(await pipeline.process(f.data, f.width, f.height, f.time)));
    onProgress?.(f.index + 1, info.frames);
  }
  return trackDocument({ file: path.split(/[\\/]/).pop(), width: info.width, height: info.height, fps: info.fps }, frames);
}
