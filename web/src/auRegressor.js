// The AU regressor task: an aligned face crop (from the tracker's landmarks, made by the C++ core)
// -> a compact CNN in onnxruntime-web -> an AuVector of 24 intensities in 0..1.
//
//   const regressor = await createAuRegressor();
//   const aus = await regressor.run(cropRgb);   // Float32Array(24), reused between calls
import * as ort from 'onnxruntime-web/wasm';
import { AU_COUNT } from './auNames.js';
import { loadBytes } from './assets.js';
import { configureOrt, createOrtSession } from './ortSession.js';
import { AumotionError } from './aumotionError.js';

// The int8 model is the default: about 1.4x faster in onnxruntime-web and 3.7x smaller, for a
// validation loss within 0.001 of the float model (models/MODEL_CARD_au24.md).
export const AU_MODEL_URL = new URL('../../models/au24.int8.onnx', import.meta.url);
// The float model is for the repository's tests and benchmarks: the npm package ships only the int8
// model. Its path is not a literal on purpose, so that bundlers (vite, webpack) do not look for it.
const AU_MODEL_FLOAT_PATH = '../../models/au24.onnx';
export const AU_MODEL_FLOAT_URL = new URL(AU_MODEL_FLOAT_PATH, import.meta.url);
/** Side of the crop the model expects (pixels); the tracker makes it with tracker.crop(). */
export const AU_INPUT_SIZE = 96;

/** True inside a Web Worker. */
const IN_WORKER = typeof WorkerGlobalScope !== 'undefined' && globalThis instanceof WorkerGlobalScope;

function defaultThreads() {
  // Threads only where SharedArrayBuffer is usable (a cross-origin isolated page, or Node), and not
  // by default inside a worker: onnxruntime-web starts its threads from its own script URL, which a
  // bundler (vite) folds into our worker's bundle, and those threads then never start. In a worker
  // the pipeline is already off the page's thread; one ORT thread costs ~0.3 ms a frame (bench).
  // Nor on fewer than 4 cores: there a second ORT thread competes with the tracker and the page, and
  // the whole frame gets slower (docs/BENCHMARKS.md, 2 threads on 2 cores).
  const isolated = globalThis.crossOriginIsolated === true || typeof process !== 'undefined';
  const cores = globalThis.navigator?.hardwareConcurrency ?? 1;
  return isolated && !IN_WORKER && cores >= 4 ? Math.min(4, cores) : 1;
}

export class AuRegressor {
  constructor(session, size) {
    this._session = session;
    this.size = size;
    this._input = new Float32Array(3 * size * size);
    this._tensor = new ort.Tensor('float32', this._input, [1, 3, size, size]);
    this._inputName = session.inputNames[0];
    this._outputName = session.outputNames[0];
    /** The AuVector of the last run (reused). */
    this.aus = new Float32Array(AU_COUNT);
  }

  /** `crop`: size*size*3 RGB bytes from tracker.crop(). Returns this.aus. */
  async run(crop) {
    const n = this.size * this.size;
    if (!crop || crop.length !== n * 3) throw new AumotionError('BAD_ARGUMENT', `the AU crop must be ${this.size}x${this.size} RGB (${n * 3} bytes), got ${crop?.length}`);
    // HWC uint8 -> CHW float in [0, 1] (the training normalisation).
    const x = this._input;
    for (let i = 0, j = 0; i < n; i++, j += 3) {
      x[i] = crop[j] / 255;
      x[n + i] = crop[j + 1] / 255;
      x[2 * n + i] = crop[j + 2] / 255;
    }
    const out = await this._session.run({ [this._inputName]: this._tensor });
    const y = out[this._outputName].data;
    for (let k = 0; k < AU_COUNT; k++) this.aus[k] = Math.min(1, Math.max(0, y[k]));
    out[this._outputName].dispose?.();
    return this.aus;
  }

  async dispose() {
    await this._session?.release?.();
    this._session = null;
  }
}

/**
 * @typedef {object} AuRegressorOptions
 * @property {string|URL|Uint8Array} [model] default: the package's models/au24.int8.onnx
 * @property {number} [threads]   onnxruntime-web threads (default: up to 4 where cross-origin isolated or in Node, else 1)
 * @property {string|object} [wasmPaths] where onnxruntime-web finds its .wasm (default: beside its script)
 */

/**
 * @param {AuRegressorOptions} [opts]
 * @returns {Promise<AuRegressor>}
 */
export async function createAuRegressor({ model, threads, wasmPaths } = {}) {
  configureOrt({ threads: threads ?? defaultThreads(), wasmPaths });
  const bytes = await loadBytes(model ?? AU_MODEL_URL, 'AU model');
  const session = await createOrtSession(bytes, 'the AU model');
  const dims = session.inputMetadata?.[0]?.shape;
  const size = Array.isArray(dims) && typeof dims[2] === 'number' ? dims[2] : AU_INPUT_SIZE;
  const regressor = new AuRegressor(session, size);
  regressor.threads = ort.env.wasm.numThreads; // onnxruntime-web's setting is global: the first session fixes it
  return regressor;
}
