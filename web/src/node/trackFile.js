// Runs the pipeline over one image or video file and builds the `aumotion track` document.
import { toTrackFrame } from '../trackSchema.js';
import { TRACK_SCHEMA_VERSION, trackDocument } from '../trackExport.js';
import { decodeFrames, probeAsync } from './ffmpegSource.js';

export { TRACK_SCHEMA_VERSION };

/**
 * probeAsync(path) started now, for a trackFile() call later (e.g. after the pipeline has loaded):
 * its failure is reported by that call, so it must not count as an unhandled rejection meanwhile.
 */
function startProbe(path) {
  const info = probeAsync(path);
  info.catch(() => {});
  return info;
}

/**
 * An input opened now, for a trackFile() call later: its probe, and its decoder already started
 * (ffmpeg starts and decodes the first frames while the pipeline loads, instead of after: the one-frame
 * `track` waited about 0.1 s on it). Iterate `frames` once, or close() it.
 * @returns {{ info: Promise<object>, frames: AsyncIterable<object> & { close: () => Promise<void> } }}
 */
function startInput(path) {
  const info = startProbe(path);
  const gen = (async function* () { yield* decodeFrames(path, await info); })();
  const first = gen.next();
  first.catch(() => {}); // reported by trackFile, which awaits `info` first
  const frames = {
    async *[Symbol.asyncIterator]() {
      for (let r = await first; !r.done; r = await gen.next()) yield r.value;
    },
    close: () => gen.return().catch(() => {}),
  };
  return { info, frames };
}

/**
 * startInput(path), then `load()` (the pipeline, which the input's probe and first frames overlap):
 * both, or, when `load` fails, the started decoder closed and the error thrown.
 * @template T
 * @param {string} path
 * @param {() => Promise<T>} load
 * @returns {Promise<{ opened: ReturnType<typeof startInput>, loaded: T }>}
 */
export async function startInputWhile(path, load) {
  const opened = startInput(path);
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
 * @param {{ onProgress?: (done: number, total: number) => void, opened?: ReturnType<typeof startInput> }} [opts]
 *   `opened`: from startInputWhile(path, ...), started while the pipeline loaded
 */
export async function trackFile(pipeline, path, { onProgress, opened } = {}) {
  try {
    const info = await (opened?.info ?? probeAsync(path));
    pipeline.reset(); // each input on its own: no state carried from the previous file
    const frames = [];
    for await (const f of opened?.frames ?? decodeFrames(path, info)) {
      frames.push(toTrackFrame(await pipeline.process(f.data, f.width, f.height, f.time)));
      onProgress?.(f.index + 1, info.frames);
    }
    return trackDocument({ file: path.split(/[\\/]/).pop(), width: info.width, height: info.height, fps: info.fps }, frames);
  } finally {
    await opened?.frames.close(); // a decoder that was not read to its end (an error) stops
  }
}
