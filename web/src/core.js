// One instance of the WebAssembly core per realm (page, worker or Node process), shared by all
// trackers: the module is compiled once.
import createAumotionCore from '../../wasm/dist/aumotion_core.js';
import { ASSET_URLS, loadBytes } from './assets.js';
import { AumotionError } from './aumotionError.js';

let corePromise = null;

/** The instantiated core module. `wasm` overrides where the .wasm comes from (URL or bytes). */
export function loadCore({ wasm } = {}) {
  if (!corePromise || wasm) {
    const promise = loadBytes(wasm ?? ASSET_URLS.coreWasm, 'WebAssembly core')
      .then(instantiatePair)
      .catch((err) => {
        if (err instanceof AumotionError) throw err;
        const oom = err instanceof RangeError && /memory/i.test(err.message);
        throw new AumotionError(oom ? 'OUT_OF_MEMORY' : 'INTERNAL', `the WebAssembly core cannot be started: ${err?.message ?? err}`, { cause: err });
      });
    if (wasm) return promise;
    corePromise = promise.catch((err) => {
      corePromise = null; // let a later call retry (e.g. after a network error)
      throw err;
    });
  }
  return corePromise;
}

/**
 * The core module from a .wasm, checked against this aumotion_core.js: emscripten's .js and .wasm only
 * work as a pair (the .js calls the .wasm's exports by name and provides its imports), so a .wasm of
 * another build, or not a core at all, is refused with MODEL before anything runs, naming what does
 * not match. (wasm/build.sh keeps the names unminified, so two builds with the same functions pair.)
 */
function instantiatePair(wasmBinary) {
  return new Promise((resolve, reject) => {
    const refuse = (what, cause) => reject(new AumotionError('MODEL', `the WebAssembly core (.wasm) is not a build of this aumotion_core.js: ${what}`, { cause }));
    const moduleArg = {
      // emscripten calls this instead of instantiating the bytes itself, and waits for receive(). It runs
      // the rest of the factory first, so by the time the module is compiled, moduleArg holds a wrapper
      // `_name` for every export `name` the .js calls.
      instantiateWasm(imports, receive) {
        WebAssembly.compile(wasmBinary).then((module) => {
          const missing = WebAssembly.Module.imports(module).find((i) => !(imports[i.module] && i.name in imports[i.module]));
          if (missing) return refuse(`it imports ${missing.module}.${missing.name}, which this .js does not provide`);
          const has = new Set(WebAssembly.Module.exports(module).map((e) => e.name));
          const needed = ['memory', ...Object.keys(moduleArg).filter((k) => k.startsWith('_') && typeof moduleArg[k] === 'function').map((k) => k.slice(1))];
          const absent = needed.find((name) => !has.has(name));
          if (absent) return refuse(`it has no export ${absent}`);
          return WebAssembly.instantiate(module, imports).then((instance) => receive(instance, module));
        }, (err) => refuse(`not WebAssembly (${err.message})`, err)).catch(reject);
        return {}; // the exports arrive through receive()
      },
    };
    createAumotionCore(moduleArg).then(resolve, reject);
  });
}

/** Copies `bytes` into WASM memory, calls fn(ptr, length), frees it. */
export function withHeapBytes(core, bytes, fn) {
  const ptr = core._malloc(bytes.length);
  if (!ptr) throw new AumotionError('OUT_OF_MEMORY', 'out of WebAssembly memory');
  try {
    core.HEAPU8.set(bytes, ptr);
    return fn(ptr, bytes.length);
  } finally {
    core._free(ptr);
  }
}

/** The NUL-terminated UTF-8 string at `ptr` in WASM memory. */
export function readCString(core, ptr) {
  if (!ptr) return '';
  const heap = core.HEAPU8;
  let end = ptr;
  while (heap[end]) end++;
  return new TextDecoder().decode(heap.subarray(ptr, end));
}

const abiCache = new WeakMap();

/** The version of the core's ABI this code reads (wasm/src/abi.hpp kVersion). */
export const CORE_ABI_VERSION = 1;

/**
 * The core's ABI (wasm/src/abi.hpp), as au_abi_json() reports it.
 * @typedef {{ offset: number, length: number }} AbiField  a field of a float array
 * @typedef {object} CoreAbi
 * @property {number} version
 * @property {number} maxFrameSide
 * @property {number} minBoxSide  the smallest face box side au_tracker_fit_box / au_tracker_acquire take, px
 * @property {number} resultSize
 * @property {Record<string, AbiField>} result
 * @property {number} poseSize
 * @property {Record<string, AbiField>} pose
 * @property {Record<string, number>} options
 * @property {string[]} modes
 * @property {Record<string, number>} status
 */

/**
 * The core's ABI as it reports it (au_abi_json, defined once in wasm/src/abi.hpp): the result and
 * pose layouts (`{ offset, length }` in floats per field), `resultSize`, `poseSize`, the option keys,
 * the mode names, the return codes (`status`), `maxFrameSide` and `minBoxSide`. Read once per core, frozen.
 * @param {object} core
 * @returns {CoreAbi}
 */
export function coreAbi(core) {
  let abi = abiCache.get(core);
  if (abi) return abi;
  if (typeof core._au_abi_json !== 'function') {
    throw new AumotionError('INTERNAL', 'the WebAssembly core does not report its ABI (au_abi_json): it is older than this code; rebuild wasm/dist (wasm/build.sh)');
  }
  abi = JSON.parse(readCString(core, core._au_abi_json()));
  if (abi.version !== CORE_ABI_VERSION) {
    throw new AumotionError('INTERNAL', `the WebAssembly core's ABI is version ${abi.version}, this code reads version ${CORE_ABI_VERSION}: rebuild wasm/dist or update the package`);
  }
  deepFreeze(abi);
  abiCache.set(core, abi);
  return abi;
}

function deepFreeze(o) {
  for (const v of Object.values(o)) if (v && typeof v === 'object') deepFreeze(v);
  return Object.freeze(o);
}
