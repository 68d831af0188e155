// The one avatar binding: how aumotion reads an avatar file and decides what in it to drive. The
// three.js rig (avatarRig.js), the glTF exporter (animationExporter.js), the CLI and format loaders
// (VRM) all go through here, so an avatar binds, fails and is described the same way everywhere.
// No three.js and no glTF library: a loader parses the file its own way, describes the parsed scene
// (AvatarDescription: node names, parents, joints, morph-target names) and gets back what to drive.
//
//   const { bytes, label } = await readAvatarSource(source);     // URL, bytes or Blob; size-capped
//   const { format, json } = sniffGltf(bytes, label);             // NOT_GLTF / PARSE before parsing
//   ... parse with any glTF library, describe its scene ...
//   const binding = bindAvatar(description, { label, measure });  // head node, pivot, AU morphs
//
// Which node turns. Skinned avatars: the best-ranked, shallowest joint by headNodeRank (a `Head`
// bone beats a `Neck`; `HeadTop_End`-style tips are never chosen). Unskinned avatars: the
// best-ranked, shallowest node that holds a mesh (the default avatar's `Head`, whose origin is the
// neck pivot), else the scene root. A format that names its head (a VRM humanoid's head bone) gives
// it as `description.head`. The pivot is the node's origin for a joint, or when the origin lies in
// the head's box grown by a quarter each way; otherwise (e.g. a head exported with its origin at a
// body's feet) an estimated neck: box centre in x and z, a quarter of the way up from the bottom.
import { AU_NAMES } from './auNames.js';
import { AumotionError } from './aumotionError.js';
import { headNodeRank, resolveMorphTargets } from './avatarMorphNames.js';

/** The package's avatar (public/avatars/aumotion-head.glb). */
export const DEFAULT_AVATAR_URL = new URL('../../public/avatars/aumotion-head.glb', import.meta.url);

/** Largest avatar file accepted unless a caller passes its own `maxBytes`. */
export const MAX_AVATAR_BYTES = 64 * 1024 * 1024;

/**
 * @typedef {string|URL|ArrayBuffer|ArrayBufferView|Blob} AvatarSource
 *   a URL (in Node a file: URL or a path-like string is read from disk), the file's bytes, or a Blob/File
 * @typedef {[number, number, number]} Vec3
 * @typedef {{ min: ArrayLike<number>, max: ArrayLike<number> }} AvatarBox  axis-aligned, root frame; min > max = empty
 */

const MB = (n) => (n < 10 * 1024 ? `${n} bytes` : `${(n / 1024 / 1024).toFixed(n < 1024 * 1024 ? 2 : 1)} MB`);

const tooLarge = (label, size, maxBytes, atLeast = false) => new AumotionError('TOO_LARGE',
  `${label} is ${atLeast ? 'over ' : ''}${MB(atLeast ? maxBytes : size)}; avatars are limited to ${MB(maxBytes)}.`);

const notGltf = (label, what) => new AumotionError('NOT_GLTF',
  `${label} is not a glTF 3D model (.glb or .gltf)${what ? `: it ${what}` : ''}. Export the avatar as glTF 2.0 with its blend shapes (morph targets).`);

const cannotRead = (label, why, cause) => new AumotionError('FETCH', `${label} could not be ${why}.`, { cause });

// ---- reading ------------------------------------------------------------------------------------

/**
 * The bytes of an avatar, refused (TOO_LARGE) before they are read whenever the size is known first
 * (a Blob, a file on disk, a Content-Length), else as soon as the download passes `maxBytes`.
 * @param {AvatarSource} source
 * @param {{ maxBytes?: number }} [options]
 * @returns {Promise<{ bytes: Uint8Array, label: string, basePath: string }>} `label` names the avatar
 *   in messages ("The avatar \"x.glb\""); `basePath` is where a .gltf's relative files are ('' for bytes)
 * @throws {AumotionError} FETCH, NOT_FOUND (no such file on disk), TOO_LARGE, NOT_GLTF (a folder), BAD_ARGUMENT
 */
export async function readAvatarSource(source, { maxBytes = MAX_AVATAR_BYTES } = {}) {
  if (typeof source === 'string' || source instanceof URL) return readUrl(String(source), maxBytes);
  if (source instanceof ArrayBuffer || ArrayBuffer.isView(source)) {
    const bytes = source instanceof ArrayBuffer ? new Uint8Array(source) : new Uint8Array(source.buffer, source.byteOffset, source.byteLength);
    if (bytes.byteLength > maxBytes) throw tooLarge('The avatar file', bytes.byteLength, maxBytes);
    return { bytes, label: 'The avatar file', basePath: '' };
  }
  if (source && typeof source.arrayBuffer === 'function' && typeof source.size === 'number') {
    const label = source.name ? `The avatar "${source.name}"` : 'The avatar file';
    if (source.size > maxBytes) throw tooLarge(label, source.size, maxBytes);
    return { bytes: new Uint8Array(await source.arrayBuffer()), label, basePath: '' };
  }
  throw new AumotionError('BAD_ARGUMENT', 'an avatar source must be a URL, an ArrayBuffer/Uint8Array, or a Blob/File');
}

async function readUrl(url, maxBytes) {
  const path = url.split(/[?#]/)[0];
  let name = path.split('/').pop() || url;
  try { name = decodeURIComponent(name); } catch { /* keep it encoded */ }
  const label = `The avatar "${name}"`;
  const basePath = url.slice(0, path.lastIndexOf('/') + 1);
  const isNode = !!globalThis.process?.versions?.node;
  const resolved = new URL(url, await baseUrl(isNode));
  const bytes = isNode && resolved.protocol === 'file:' ? await readFileUrl(resolved, label, maxBytes) : await download(url, label, maxBytes);
  return { bytes, label, basePath };
}

// What a relative URL is relative to: the page, or in Node the working directory (a path).
async function baseUrl(isNode) {
  if (globalThis.location?.href || !isNode) return globalThis.location?.href;
  const { pathToFileURL } = await import('node:url');
  return pathToFileURL(`${globalThis.process.cwd()}/`).href;
}

// Node: the size and the kind of entry are checked before anything is read.
async function readFileUrl(url, label, maxBytes) {
  const { readFile, stat } = await import('node:fs/promises');
  const { fileURLToPath } = await import('node:url');
  const path = fileURLToPath(url);
  let info;
  try {
    info = await stat(path);
  } catch (err) {
    if (err.code === 'ENOENT') throw new AumotionError('NOT_FOUND', `${label} could not be read (no such file).`, { cause: err });
    throw cannotRead(label, `read (${err.code ?? err.message})`, err);
  }
  if (info.isDirectory()) throw notGltf(label, 'is a folder');
  if (info.size > maxBytes) throw tooLarge(label, info.size, maxBytes);
  try {
    return new Uint8Array(await readFile(path));
  } catch (err) {
    throw cannotRead(label, `read (${err.code ?? err.message})`, err);
  }
}

async function download(url, label, maxBytes) {
  let res;
  try {
    res = await fetch(url);
  } catch (err) {
    throw cannotRead(label, `downloaded (${err?.message ?? err})`, err);
  }
  if (!res.ok) throw cannotRead(label, `downloaded (HTTP ${res.status}${res.statusText ? ' ' + res.statusText : ''})`);
  const declared = Number(res.headers.get('content-length'));
  if (declared > maxBytes) {
    res.body?.cancel?.();
    throw tooLarge(label, declared, maxBytes);
  }
  return readLimited(res, maxBytes, (size) => tooLarge(label, size, maxBytes, true));
}

// Reads a response body, giving up as soon as it passes maxBytes (servers may omit Content-Length).
async function readLimited(res, maxBytes, overLimit) {
  if (!res.body?.getReader) {
    const bytes = new Uint8Array(await res.arrayBuffer());
    if (bytes.byteLength > maxBytes) throw overLimit(bytes.byteLength);
    return bytes;
  }
  const reader = res.body.getReader();
  const chunks = [];
  let total = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    total += value.byteLength;
    if (total > maxBytes) {
      reader.cancel();
      throw overLimit(total);
    }
    chunks.push(value);
  }
  if (chunks.length === 1) return chunks[0];
  const bytes = new Uint8Array(total);
  let at = 0;
  for (const c of chunks) { bytes.set(c, at); at += c.byteLength; }
  return bytes;
}

// ---- sniffing -----------------------------------------------------------------------------------

const SIGNATURES = [
  [[0x89, 0x50, 0x4e, 0x47], 'a PNG image'], [[0xff, 0xd8, 0xff], 'a JPEG image'], [[0x50, 0x4b, 0x03, 0x04], 'a ZIP archive'],
  [[0x47, 0x49, 0x46, 0x38], 'a GIF image'], [[0x25, 0x50, 0x44, 0x46], 'a PDF document'],
];
const GLB_MAGIC = [0x67, 0x6c, 0x54, 0x46]; // "glTF"

/**
 * What the bytes are, checked before a glTF library sees them, so that a wrong file gets a message
 * that says what it is instead of a parser's complaint.
 * @param {Uint8Array} bytes
 * @param {string} [label] the avatar in messages (readAvatarSource's `label`)
 * @returns {{ format: 'glb'|'gltf', json: object|null, vrm: VrmVersion|null }} `json`: a .gltf's parsed
 *   JSON (null for a GLB); `vrm`: the VRM version its extensions declare ('0': `VRM`, '1': `VRMC_vrm`),
 *   whatever the file's name (a .vrm is a GLB), null for plain glTF
 * @throws {AumotionError} NOT_GLTF (empty, an image, text, FBX, OBJ, JSON that is not glTF), PARSE (a truncated GLB)
 */
export function sniffGltf(bytes, label = 'The avatar file') {
  if (bytes.byteLength === 0) throw notGltf(label, 'is empty');
  if (GLB_MAGIC.every((b, i) => bytes[i] === b)) {
    checkGlbLength(bytes, label);
    return { format: 'glb', json: null, vrm: vrmVersion(glbJsonChunk(bytes)) };
  }
  for (const [sig, what] of SIGNATURES) if (sig.every((b, i) => bytes[i] === b)) throw notGltf(label, `looks like ${what}`);
  const head = new TextDecoder().decode(bytes.subarray(0, 32));
  if (head.startsWith('Kaydara FBX Binary') || /^; FBX/.test(head)) throw notGltf(label, 'is an FBX file (convert it to glTF, e.g. with Blender)');
  let i = bytes[0] === 0xef && bytes[1] === 0xbb && bytes[2] === 0xbf ? 3 : 0; // UTF-8 byte order mark
  while (i < bytes.length && (bytes[i] === 0x20 || bytes[i] === 0x09 || bytes[i] === 0x0a || bytes[i] === 0x0d)) i++;
  if (bytes[i] !== 0x7b /* { */) {
    if (/^(v|vn|vt|o|g|mtllib|#)\s/m.test(head)) throw notGltf(label, 'looks like an OBJ file, which has no blend shapes');
    throw notGltf(label, '');
  }
  let json;
  try {
    json = JSON.parse(new TextDecoder().decode(bytes));
  } catch {
    throw notGltf(label, 'is not valid JSON');
  }
  if (!json || typeof json.asset !== 'object') throw notGltf(label, 'is JSON without a glTF "asset" field');
  return { format: 'gltf', json, vrm: vrmVersion(json) };
}

/** @typedef {'0'|'1'} VrmVersion  VRM 0.x (the `VRM` extension) or VRM 1.0 (`VRMC_vrm`) */

/**
 * The VRM version a glTF's JSON declares: '1' for `VRMC_vrm`, '0' for `VRM` (in extensionsUsed or
 * as a root extension), else null. VRM 1.0 wins when a file carries both.
 * @param {any} json
 * @returns {VrmVersion|null}
 */
export function vrmVersion(json) {
  const used = Array.isArray(json?.extensionsUsed) ? json.extensionsUsed : [];
  const has = (name) => used.includes(name) || (json?.extensions && typeof json.extensions === 'object' && name in json.extensions);
  return has('VRMC_vrm') ? '1' : has('VRM') ? '0' : null;
}

// A GLB's JSON chunk, parsed; null when it cannot be (the glTF loader then reports why).
function glbJsonChunk(bytes) {
  if (bytes.byteLength < 20) return null;
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const length = view.getUint32(12, true);
  if (view.getUint32(16, true) !== 0x4e4f534a /* "JSON" */ || 20 + length > bytes.byteLength) return null;
  try {
    return JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + length)));
  } catch {
    return null;
  }
}

// A GLB whose header promises more bytes than there are was cut short (an interrupted download).
function checkGlbLength(bytes, label) {
  const n = bytes.byteLength;
  const declared = n >= 12 ? new DataView(bytes.buffer, bytes.byteOffset, n).getUint32(8, true) : 0;
  const says = declared > n ? `its header says ${declared} bytes, but the file has only ${n}`
    : n < 20 ? `it has only ${n} bytes, less than a GLB header` : '';
  if (says) throw new AumotionError('PARSE', `${label} is a truncated GLB file: ${says}. Download or export it again.`);
}

/**
 * The PARSE error for bytes that passed sniffGltf but that the glTF library could not read.
 * @param {string} label
 * @param {'glb'|'gltf'} format
 * @param {unknown} cause what the library threw
 */
export function unreadableGltf(label, format, cause) {
  const reason = String(cause?.message ?? cause).replace(/^[\w.]*Loader:\s*/, ''); // "THREE.GLTFLoader: ..."
  return new AumotionError('PARSE', `${label} looks like a ${format === 'glb' ? 'GLB' : 'glTF'} file but could not be read: ${reason}`, { cause });
}

// ---- binding ------------------------------------------------------------------------------------

/**
 * A parsed avatar as any loader sees it (three.js objects, glTF-Transform nodes, a VRM).
 * @typedef {object} AvatarDescription
 * @property {AvatarNode[]} nodes  every node below the scene root, depth first (a node, then its children in order)
 * @property {MorphSet[]} morphSets  what has named morph weights: each mesh's morph targets, or a VRM's expressions
 * @property {number} [head]  the head node's index when the format names it (a VRM humanoid's head bone): no ranking then
 *
 * @typedef {object} AvatarNode
 * @property {string} name
 * @property {number} parent  index in `nodes`; -1 below the scene root
 * @property {boolean} [mesh]  holds a mesh itself
 * @property {boolean} [skinned]  holds a skinned mesh
 * @property {boolean} [joint]  is a joint (bone) of a skin
 *
 * @typedef {object} MorphSet
 * @property {string[]} names  by target index
 * @property {(target: number) => boolean} [moves]  whether a target moves any vertex (asked only of bound ones; absent: all do)
 *
 * @typedef {object} MorphBinding
 * @property {number} set     index in `morphSets`
 * @property {number} target  target index in that set
 * @property {string} name    the target's name
 * @property {number} au      index in AU_NAMES
 *
 * @typedef {object} AvatarBinding
 * @property {number} head  the node the head pose turns (index in `nodes`); -1: the scene root
 * @property {Vec3} pivot   the point it turns about (root frame)
 * @property {boolean} pivotIsOrigin  the pivot is the node's own origin (else the node also moves)
 * @property {AvatarBox} headBox  the head at rest (root frame): the box `measure` gave, or the whole avatar's
 * @property {MorphBinding[]} morphs  set by set, in AU_NAMES order within a set
 * @property {string[]} supported  AU ids this avatar can show
 * @property {string[]} missing    AU ids it cannot (no target of that name, or only targets that move nothing)
 */

/**
 * Binds a described avatar: its morph targets to our 24 AUs (names resolved by avatarMorphNames.js)
 * and the head node and pivot the head pose turns.
 * @param {AvatarDescription} description
 * @param {{ label?: string, measure: (node: number) => { origin: ArrayLike<number>, box: AvatarBox }, morphsRequired?: boolean }} options
 *   `measure(node)`: that node's origin and the box of the head's vertices at rest, root frame
 *   (node -1: the scene root, and the whole avatar's box); `morphsRequired: false`: no AU morph
 *   target binds as `morphs: []` instead of throwing (a format with other ways to move the face: VRM presets)
 * @returns {AvatarBinding}
 * @throws {AumotionError} NO_MESH, NO_MORPH_TARGETS
 */
export function bindAvatar(description, { label = 'The avatar', measure, morphsRequired = true }) {
  const { nodes, morphSets } = description;
  if (!nodes.some((n) => n.mesh)) throw new AumotionError('NO_MESH', `${label} has no mesh: there is nothing to show.`);
  const morphs = bindMorphs(morphSets, label, morphsRequired);
  const bound = new Set(morphs.map((m) => AU_NAMES[m.au]));
  const head = description.head ?? chooseHead(nodes);
  return {
    head,
    ...choosePivot(head, !!nodes[head]?.joint, measure),
    morphs,
    supported: AU_NAMES.filter((id) => bound.has(id)),
    missing: AU_NAMES.filter((id) => !bound.has(id)),
  };
}

function bindMorphs(morphSets, label, required) {
  const morphs = [], allNames = new Set(), emptyNamed = new Set();
  morphSets.forEach(({ names, moves }, set) => {
    names.forEach((n) => allNames.add(n));
    resolveMorphTargets(names).forEach((targets, au) => {
      for (const target of targets) {
        if (moves && !moves(target)) emptyNamed.add(AU_NAMES[au]);
        else morphs.push({ set, target, name: names[target], au });
      }
    });
  });
  if (!morphs.length && required) throw noMorphError(label, allNames, emptyNamed);
  return morphs;
}

function noMorphError(label, allNames, emptyNamed) {
  const looked = 'ARKit blend-shape names such as eyeBlinkLeft, eyeBlinkRight, jawOpen, mouthSmileLeft, browOuterUpLeft, cheekPuff '
    + '(also with _L/_R suffixes, any capitalisation, or a prefix like "blendShape1.")';
  const fail = (message) => new AumotionError('NO_MORPH_TARGETS', message);
  if (allNames.size === 0) return fail(`${label} has no morph targets (blend shapes), so its face cannot move. aumotion needs ${looked}.`);
  if (emptyNamed.size) {
    return fail(`${label} has morph targets named for facial expressions (${[...emptyNamed].slice(0, 6).join(', ')}), but they do not move any vertex.`);
  }
  const some = [...allNames].slice(0, 8).map((s) => `"${s}"`).join(', ');
  return fail(`None of the avatar's ${allNames.size} morph targets (${some}${allNames.size > 8 ? ', …' : ''}) is one aumotion can drive. It looked for ${looked}.`);
}

/** A node name as three.js's GLTFLoader gives it (PropertyBinding.sanitizeNodeName): every loader ranks the same string. */
const threeNodeName = (name) => String(name ?? '').replace(/\s/g, '_').replace(/[[\].:/]/g, '');

// The best-ranked node, the shallowest on a tie (the first in depth-first order at equal depth); -1: none.
function chooseHead(nodes) {
  const skinned = nodes.some((n) => n.skinned);
  const depth = nodes.map(() => 0), holdsMesh = nodes.map((n) => !!n.mesh);
  nodes.forEach((n, i) => { if (n.parent >= 0) depth[i] = depth[n.parent] + 1; });
  for (let i = nodes.length - 1; i >= 0; i--) if (holdsMesh[i] && nodes[i].parent >= 0) holdsMesh[nodes[i].parent] = true;
  let best = -1, bestRank = 0;
  nodes.forEach((n, i) => {
    const rank = (skinned ? n.joint : holdsMesh[i]) ? headNodeRank(threeNodeName(n.name)) : 0;
    if (rank > bestRank || (rank > 0 && rank === bestRank && depth[i] < depth[best])) { best = i; bestRank = rank; }
  });
  return best;
}

function choosePivot(head, joint, measure) {
  const { origin, box: own } = measure(head);
  const isEmpty = (b) => !(b.min[0] <= b.max[0]);
  const box = isEmpty(own) && head >= 0 ? measure(-1).box : own;
  const at = [origin[0], origin[1], origin[2]];
  if (joint) return { pivot: at, pivotIsOrigin: true, headBox: box };
  const size = [0, 1, 2].map((i) => box.max[i] - box.min[i]);
  const inside = [0, 1, 2].every((i) => at[i] >= box.min[i] - size[i] / 4 && at[i] <= box.max[i] + size[i] / 4);
  const neck = [(box.min[0] + box.max[0]) / 2, box.min[1] + size[1] / 4, (box.min[2] + box.max[2]) / 2];
  return { pivot: inside ? at : neck, pivotIsOrigin: inside, headBox: box };
}
