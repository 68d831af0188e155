// Loads the package's binary assets (WASM, models) the same way in the browser and in Node:
// URLs are resolved relative to this module, so bundlers (vite, webpack) and plain static
// folders find them; in Node a file: URL is read from disk.
import { AumotionError } from './aumotionError.js';

export const ASSET_URLS = {
  coreWasm: new URL('../../wasm/dist/aumotion_core.wasm', import.meta.url),
  sdmModel: new URL('../../models/sdm68.bin', import.meta.url),
  faceDetector: new URL('../../models/face_detector.bin', import.meta.url),
};

/** Bytes of `source`: a URL/string to fetch or read, or bytes already in memory. */
export async function loadBytes(source, what = 'asset') {
  if (source instanceof Uint8Array) return source;
  if (source instanceof ArrayBuffer) return new Uint8Array(source);
  if (ArrayBuffer.isView(source)) return new Uint8Array(source.buffer, source.byteOffset, source.byteLength);
  const url = source instanceof URL ? source : new URL(String(source), globalThis.location?.href ?? `file://${process.cwd()}/`);
  if (url.protocol === 'file:') {
    const { readFile } = await import('node:fs/promises');
    const { fileURLToPath } = await import('node:url');
    try {
      return new Uint8Array(await readFile(fileURLToPath(url)));
    } catch (err) {
      throw new AumotionError('FETCH', `cannot read the ${what} at ${fileURLToPath(url)}: ${err.code ?? err.message}`, { cause: err });
    }
  }
  let response;
  try {
    response = await fetch(url);
  } catch (err) { // offline, DNS, CORS: fetch rejects with a bare TypeError
    throw new AumotionError('FETCH', `cannot download the ${what} from ${url}: ${err?.message ?? err}`, { cause: err });
  }
  if (!response.ok) throw new AumotionError('FETCH', `cannot download the ${what} from ${url}: HTTP ${response.status}`);
  try {
    return new Uint8Array(await response.arrayBuffer());
  } catch (err) { // the connection dropped mid-body
    throw new AumotionError('FETCH', `cannot download the ${what} from ${url}: ${err?.message ?? err}`, { cause: err });
  }
}
