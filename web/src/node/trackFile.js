// Runs the pipeline over one image or video file and builds the `aumotion track` document.
import { toTrackFrame } from '../trackSchema.js';
import { TRACK_SCHEMA_VERSION, trackDocument } from '../trackExport.js';
import { openVideo } from './ffmpegSource.js';

export { TRACK_SCHEMA_VERSION };

/**
 * openVideo(path), then `load()` (the pipeline, which the input's probe and first frames overlap):
 * both, or, when `load` fails, the started decoder closed and the error thrown.
 * @template T
 * @param {string} path
 * @param {() => Promise<T>} load
 * @returns {Promise<{ opened: ReturnType<typeof openVideo>, loaded: T }>}
 */
export async function startInputWhile(path, load) {
  const opened = openVideo(path); // ffprobe and ffmpeg start while the pipeline loads
  try {
    return { opened, loaded: await load() };
  } catch (err) {
    await opened.frames.close();
    throw err;
  }
}

/**
 * @param {import('../pipeline.js').Aumotion} pipeline
 * @param {string} path
 * @param {{ onProgress?: (done: number, total: number) => void, opened?: ReturnType<typeof openVideo> }} [opts]
 *   `opened`: from startInputWhile(path, ...), started while the pipeline loaded
 */
export async function trackFile(pipeline, path, { onProgress, opened } = {}) {
  try {
    opened ??= openVideo(path);
    const info = await opened.info;
    pipeline.reset(); // each input on its own: no state carried from the previous file
    const frames = [];
    for await (const f of opened.frames) {
      frames.push(toTrackFrame(await pipeline.process(f.data, f.width, f.height, f.time)));
      onProgress?.(f.index + 1, info.frames);
    }
    return trackDocument({ file: path.split(/[\\/]/).pop(), width: info.width, height: info.height, fps: info.fps }, frames);
  } finally {
    await opened.frames.close(); // a decoder that was not read to its end (an error) stops
  }
}
