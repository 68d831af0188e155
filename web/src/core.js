// One instance of the WebAssembly core per realm (page, worker or Node process), shared by all
// trackers: the module is compiled once.
import createAumotionCore from '../../wasm/dist/aumotion_core.js';
import { ASSET_URLS, loadBytes } from './assets.js';

let corePromise = null;

/** The instantiated core module. `wasm` overrides where the .wasm comes from (URL or bytes). */
export function loadCore({ wasm } = {}) {
  if (!corePromise || wasm) {
    const promise = loadBytes(wasm ?? ASSET_URLS.coreWasm, 'WebAssembly core')
      .then((wasmBinary) => createAumotionCore({ wasmBinary }));
    if (wasm) return promise;
    corePromise = promise.catch((err) => {
      corePromise = null; // let a later call retry (e.g. after a network error)
      throw err;
    });
  }
  return corePromise;
}

/** Copies `bytes` into WASM memory, calls fn(ptr, length), frees it. */
export function withHeapBytes(core, bytes, fn) {
  const ptr = core._malloc(bytes.length);
  if (!ptr) throw new Error('aumotion: out of WebAssembly memory');
  try {
    core.HEAPU8.set(bytes, ptr);
    return fn(ptr, bytes.length);
  } finally {
    core._free(ptr);
  }
}
