// onnxruntime-web's settings and how a model is opened in it: the one way the AU regressor and the
// face detector do both.
import * as ort from 'onnxruntime-web/wasm';
import { AumotionError } from './aumotionError.js';

// The shipped models carry this metadata key: their graphs are already what onnxruntime's
// optimiser makes of them (models/tools/ort_optimize.py), so optimising again at load is pure
// cold-start cost (~350 ms of a 1.5 s Node start measured there; a frame runs no slower).
// Also in models/tools/ort_optimize.py.
export const PREOPTIMIZED_KEY = 'aumotion.ort_optimized';
const KEY_BYTES = new TextEncoder().encode(PREOPTIMIZED_KEY);

/**
 * Applies the given onnxruntime-web settings; an absent one stays as it is. Its environment is global
 * and the first session fixes the thread count, so the AU regressor, created first, sets the default.
 * @param {{ threads?: number, wasmPaths?: string|object }} settings
 */
export function configureOrt({ threads, wasmPaths } = {}) {
  if (threads != null) ort.env.wasm.numThreads = threads;
  if (wasmPaths) ort.env.wasm.wasmPaths = wasmPaths;
  ort.env.wasm.simd = true;
}

/** True when the ONNX bytes hold the pre-optimised mark (a metadata_props key, stored verbatim). */
export function isPreoptimized(bytes) {
  const first = KEY_BYTES[0], n = KEY_BYTES.length;
  for (let i = bytes.indexOf(first); i >= 0 && i + n <= bytes.length; i = bytes.indexOf(first, i + 1)) {
    let j = 1;
    while (j < n && bytes[i + j] === KEY_BYTES[j]) j++;
    if (j === n) return true;
  }
  return false;
}

/** The session options for these model bytes: optimised at load unless the file already is. */
export function sessionOptions(bytes) {
  return { executionProviders: ['wasm'], graphOptimizationLevel: isPreoptimized(bytes) ? 'disabled' : 'all' };
}

/**
 * An InferenceSession for `bytes`; onnxruntime's failure becomes a MODEL error naming `what`.
 * @param {Uint8Array} bytes
 * @param {string} what e.g. 'the AU model'
 */
export async function createOrtSession(bytes, what) {
  try {
    return await ort.InferenceSession.create(bytes, sessionOptions(bytes));
  } catch (err) {
    throw new AumotionError('MODEL', `${what} cannot be loaded (${String(err?.message ?? err).split('\n')[0]})`, { cause: err });
  }
}
