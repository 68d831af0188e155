// Bakes a track (per-frame AUs + head pose) into the avatar as a glTF animation: the avatar .glb
// with one Animation: a `weights` channel on every mesh node with AU morph targets (all its targets
// per key, unbound ones 0), and a `rotation` channel on the head node, one key per video frame
// (LINEAR). The head node and pivot are the rig's (avatarRig.js); where the rig turns the head about
// an estimated neck instead of the node's origin, a `translation` channel comes with the rotation.
// Face gaps follow faceGaps.js (hold, then ease to neutral). Browser and Node alike (gltf-transform
// WebIO, bytes in, bytes out). The file is plain core glTF by default (Blender and assimp read no
// meshopt), meshopt-compressed on request (`compress: 'meshopt'`): gltfPackaging.js.
//
//   const glb = await exportAnimationGlb({ avatar: bytes, frames: doc.frames, fps: doc.source.fps });
import { Logger, MathUtils, WebIO, getBounds } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { MeshoptDecoder } from 'meshoptimizer/decoder';
import { MeshoptEncoder } from 'meshoptimizer/encoder';
import { loadBytes } from './assets.js';
import { AvatarError } from './avatarError.js';
import { headNodeRank, resolveMorphTargets } from './avatarMorphNames.js';
import { fillFaceGaps } from './faceGaps.js';
import { checkCompression, packGltf } from './gltfPackaging.js';

export { AvatarError };
/** Largest avatar accepted, as the rig's DEFAULT_MAX_AVATAR_BYTES (avatarRig.js, not imported: no three.js here). */
export const MAX_AVATAR_BYTES = 64 * 1024 * 1024;
export const DEFAULT_AVATAR_URL = new URL('../../public/avatars/aumotion-head.glb', import.meta.url);

let ioPromise = null;
function getIO() {
  ioPromise ??= Promise.all([MeshoptDecoder.ready, MeshoptEncoder.ready]).then(() => new WebIO()
    .setLogger(new Logger(Logger.Verbosity.ERROR))
    .registerExtensions(ALL_EXTENSIONS)
    .registerDependencies({ 'meshopt.decoder': MeshoptDecoder, 'meshopt.encoder': MeshoptEncoder }));
  return ioPromise;
}

function isGlb(bytes) {
  return bytes.length >= 12 && bytes[0] === 0x67 && bytes[1] === 0x6c && bytes[2] === 0x54 && bytes[3] === 0x46; // "glTF"
}

function parseGltfJson(bytes) {
  const head = new TextDecoder().decode(bytes.subarray(0, 64)).trimStart();
  if (!head.startsWith('{')) return null;
  try {
    const json = JSON.parse(new TextDecoder().decode(bytes));
    return json && typeof json.asset === 'object' ? json : null;
  } catch {
    return null;
  }
}

const MB = (n) => `${(n / 1024 / 1024).toFixed(n < 1024 * 1024 ? 2 : 1)} MB`;

/**
 * Reads avatar bytes (a .glb, or a .gltf with embedded buffers) into a gltf-transform Document.
 * Throws AvatarError TOO_LARGE (over `maxBytes`), NOT_GLTF, PARSE (including a truncated .glb).
 */
export async function readAvatar(bytes, { maxBytes = MAX_AVATAR_BYTES } = {}) {
  if (bytes.length > maxBytes) throw new AvatarError(`the avatar is ${MB(bytes.length)}; avatars are limited to ${MB(maxBytes)}`, 'TOO_LARGE');
  const json = isGlb(bytes) ? null : parseGltfJson(bytes);
  if (!isGlb(bytes) && !json) throw new AvatarError('the avatar is not a glTF file (.glb or .gltf)', 'NOT_GLTF');
  if (!json) {
    const declared = new DataView(bytes.buffer, bytes.byteOffset, bytes.length).getUint32(8, true);
    if (declared > bytes.length) throw new AvatarError(`the avatar is a truncated GLB file: its header says ${declared} bytes, but the file has only ${bytes.length}`, 'PARSE');
  }
  const io = await getIO();
  try {
    return json ? await io.readJSON({ json, resources: {} }) : await io.readBinary(bytes);
  } catch (err) {
    throw new AvatarError(`the avatar cannot be read as glTF: ${err.message}`, 'PARSE');
  }
}

function sceneNodes(doc) {
  const root = doc.getRoot();
  const scene = root.getDefaultScene() ?? root.listScenes()[0];
  const nodes = [];
  const visit = (node, depth) => {
    nodes.push({ node, depth });
    node.listChildren().forEach((c) => visit(c, depth + 1));
  };
  scene?.listChildren().forEach((n) => visit(n, 0));
  return { scene, nodes };
}

/** Morph target names: gltf-transform's target names (read from mesh.extras.targetNames), else extras. */
function targetNames(mesh) {
  const own = mesh.listPrimitives()[0]?.listTargets().map((t) => t.getName()) ?? [];
  if (own.some(Boolean)) return own;
  const names = mesh.getExtras()?.targetNames ?? mesh.listPrimitives()[0]?.getExtras()?.targetNames;
  return Array.isArray(names) ? names.map(String) : [];
}

/**
 * What the exporter will animate in an avatar Document: the mesh nodes with AU morph targets (and
 * per AU the target indices), and the node(s) carrying the head rotation. Throws AvatarError
 * NO_MESH / NO_MORPH_TARGETS.
 */
export function bindAvatar(doc) {
  const { scene, nodes } = sceneNodes(doc);
  const meshNodes = nodes.filter(({ node }) => node.getMesh());
  if (!meshNodes.length) throw new AvatarError('the avatar has no mesh', 'NO_MESH');
  const meshes = [];
  for (const { node } of meshNodes) {
    const count = Math.max(0, ...node.getMesh().listPrimitives().map((p) => p.listTargets().length));
    if (!count) continue;
    const bound = resolveMorphTargets(targetNames(node.getMesh()).slice(0, count));
    if (bound.some((ids) => ids.length)) meshes.push({ node, targetCount: count, bound });
  }
  if (!meshes.length) throw new AvatarError('the avatar has none of the 24 ARKit-style morph targets aumotion drives (eyeBlinkLeft, jawOpen, ...)', 'NO_MORPH_TARGETS');
  return { meshes, ...bindHead(doc, scene, nodes) };
}

const hasMesh = (node) => !!node.getMesh() || node.listChildren().some(hasMesh);
/** A node's name as three's GLTFLoader gives it (PropertyBinding.sanitizeNodeName), which the rig ranks. */
const threeName = (name) => String(name ?? '').replace(/\s/g, '_').replace(/[[\].:/]/g, '');

/**
 * The node(s) the head rotation drives and the pivot (root frame), as the rig chooses them
 * (avatarRig.js): skinned avatars, the best-ranked shallowest joint (pivot: its origin); others,
 * the best-ranked shallowest node holding a mesh, else the scene's root nodes; the pivot is the
 * node's origin unless it lies outside the head's box (grown by a quarter), then an estimated neck.
 */
function bindHead(doc, scene, nodes) {
  const joints = new Set(doc.getRoot().listSkins().flatMap((s) => s.listJoints()));
  const skinned = nodes.some(({ node }) => node.getSkin());
  let best = null;
  for (const n of nodes) {
    const eligible = skinned ? joints.has(n.node) : hasMesh(n.node);
    const rank = eligible ? headNodeRank(threeName(n.node.getName())) : 0;
    if (rank > (best?.rank ?? 0) || (rank > 0 && rank === best.rank && n.depth < best.depth)) best = { ...n, rank };
  }
  const heads = best ? [best.node] : scene.listChildren();
  const origin = best ? best.node.getWorldTranslation() : [0, 0, 0];
  if (skinned && best) return { heads, pivot: origin, pivotIsOrigin: true };
  let box = best ? getBounds(best.node) : getBounds(scene);
  if (!(box.min[0] <= box.max[0])) box = getBounds(scene);
  const size = [0, 1, 2].map((i) => box.max[i] - box.min[i]);
  const inside = [0, 1, 2].every((i) => origin[i] >= box.min[i] - size[i] / 4 && origin[i] <= box.max[i] + size[i] / 4);
  const pivot = inside ? origin : [(box.min[0] + box.max[0]) / 2, box.min[1] + size[1] / 4, (box.min[2] + box.max[2]) / 2];
  return { heads, pivot, pivotIsOrigin: inside };
}

/**
 * Summary of an avatar (for messages and checks): bound meshes and the head node names.
 * @param {Uint8Array|ArrayBuffer|URL|string} [avatar] default: the package's avatar
 * @param {{ maxBytes?: number }} [options] the size limit (default MAX_AVATAR_BYTES)
 */
export async function inspectAvatar(avatar, { maxBytes } = {}) {
  const { meshes, heads, pivot } = bindAvatar(await readAvatar(await loadBytes(avatar ?? DEFAULT_AVATAR_URL, 'avatar'), { maxBytes }));
  return {
    meshes: meshes.map((m) => ({ name: m.node.getName(), targets: m.targetCount, boundAUs: m.bound.filter((b) => b.length).length })),
    head: heads.map((n) => n.getName()),
    pivot,
  };
}

// 4x4 matrices, column-major (glTF order).
function mul(a, b) {
  const out = new Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) out[c * 4 + r] = a[r] * b[c * 4] + a[4 + r] * b[c * 4 + 1] + a[8 + r] * b[c * 4 + 2] + a[12 + r] * b[c * 4 + 3];
  }
  return out;
}
const compose = (t, r, s) => MathUtils.compose(t, r, s, new Array(16));
const translation = (t) => compose(t, [0, 0, 0, 1], [1, 1, 1]);

/** Inverse of a node's parent world matrix, from its ancestors' TRS (S^-1 R^-1 T^-1 each). */
function parentWorldInverse(node) {
  let inv = translation([0, 0, 0]);
  for (let p = node.getParentNode(); p; p = p.getParentNode()) {
    const [x, y, z, w] = p.getRotation(), s = p.getScale();
    const local = mul(mul(compose([0, 0, 0], [0, 0, 0, 1], s.map((v) => 1 / v)), compose([0, 0, 0], [-x, -y, -z, w], [1, 1, 1])), translation(p.getTranslation().map((v) => -v)));
    inv = mul(inv, local);
  }
  return inv;
}

/**
 * Local TRS keys of `node` for root-frame head rotations q about `pivot`:
 * P^-1 T(p) R(q) T(-p) P L (P: parent world, L: rest local), as the rig does; sign-continuous.
 */
function poseKeys(node, quaternions, pivot) {
  const P = node.getParentNode()?.getWorldMatrix() ?? translation([0, 0, 0]);
  const A = mul(parentWorldInverse(node), translation(pivot));
  const B = mul(mul(translation(pivot.map((v) => -v)), P), node.getMatrix());
  const rotation = new Float32Array(quaternions.length * 4), position = new Float32Array(quaternions.length * 3);
  const t = [0, 0, 0], r = [0, 0, 0, 1], s = [1, 1, 1];
  let prev = null;
  quaternions.forEach((q, i) => {
    MathUtils.decompose(mul(mul(A, compose([0, 0, 0], Array.from(q), [1, 1, 1])), B), t, r, s);
    if (prev && r[0] * prev[0] + r[1] * prev[1] + r[2] * prev[2] + r[3] * prev[3] < 0) r.forEach((v, k) => { r[k] = -v; });
    const n = Math.hypot(...r);
    rotation.set(r.map((v) => v / n), i * 4);
    position.set(t, i * 3);
    prev = r.slice();
  });
  return { rotation, position };
}

function weightKeys(mesh, aus) {
  const T = mesh.targetCount;
  const out = new Float32Array(aus.length * T);
  aus.forEach((frame, i) => {
    mesh.bound.forEach((ids, k) => {
      for (const id of ids) out[i * T + id] = Math.max(out[i * T + id], Math.min(1, frame[k]));
    });
  });
  return out;
}

function removeAnimations(doc) {
  for (const anim of doc.getRoot().listAnimations()) {
    for (const sampler of anim.listSamplers()) {
      const accessors = [sampler.getInput(), sampler.getOutput()];
      sampler.dispose();
      for (const acc of accessors) if (acc && acc.listParents().every((p) => p === doc.getRoot())) acc.dispose();
    }
    anim.listChannels().forEach((c) => c.dispose());
    anim.dispose();
  }
}

function addChannel(doc, anim, input, node, path, values, type) {
  const buffer = doc.getRoot().listBuffers()[0];
  const output = doc.createAccessor(`${anim.getName()}_${node.getName()}_${path}`).setType(type).setArray(values).setBuffer(buffer);
  const sampler = doc.createAnimationSampler().setInput(input).setOutput(output).setInterpolation('LINEAR');
  anim.addSampler(sampler).addChannel(doc.createAnimationChannel().setTargetNode(node).setTargetPath(path).setSampler(sampler));
}

/**
 * @param {{ avatar?: Uint8Array|ArrayBuffer|URL|string, frames: object[], fps?: number, name?: string, mirror?: boolean, maxBytes?: number, compress?: 'none'|'meshopt' }} opts
 *   `avatar`: .glb bytes or a URL (default: public/avatars/aumotion-head.glb); `frames`: the
 *   `aumotion track` frames (an array or any iterable); `fps`: used for key times when frame times are missing or not increasing;
 *   `mirror`: the avatar as the subject's reflection; `maxBytes`: the avatar size limit (default MAX_AVATAR_BYTES);
 *   `compress`: 'none' (default: core glTF, no required extension; every glTF tool opens it) or 'meshopt'.
 * @returns {Promise<Uint8Array>} the .glb: the avatar (its own animations removed) + one Animation `name`
 */
export async function exportAnimationGlb({ avatar, frames, fps = 0, name = 'aumotion', mirror = false, maxBytes, compress = 'none' }) {
  checkCompression(compress);
  if (frames && !Array.isArray(frames) && typeof frames[Symbol.iterator] === 'function') frames = Array.from(frames); // e.g. TrackRecording.frames()
  if (!Array.isArray(frames) || !frames.length) throw Object.assign(new Error('no frames to export'), { code: 'NO_FRAMES' });
  const doc = await readAvatar(await loadBytes(avatar ?? DEFAULT_AVATAR_URL, 'avatar'), { maxBytes });
  const { meshes, heads, pivot, pivotIsOrigin } = bindAvatar(doc);
  const { times, aus, quaternions } = fillFaceGaps(frames, { fps, mirror });
  removeAnimations(doc);
  if (!doc.getRoot().listBuffers().length) doc.createBuffer();
  const anim = doc.createAnimation(name);
  const input = doc.createAccessor(`${name}_time`).setType('SCALAR').setArray(Float32Array.from(times)).setBuffer(doc.getRoot().listBuffers()[0]);
  for (const mesh of meshes) addChannel(doc, anim, input, mesh.node, 'weights', weightKeys(mesh, aus), 'SCALAR');
  for (const node of heads) {
    const keys = poseKeys(node, quaternions, pivot);
    addChannel(doc, anim, input, node, 'rotation', keys.rotation, 'VEC4');
    if (!pivotIsOrigin) addChannel(doc, anim, input, node, 'translation', keys.position, 'VEC3');
  }
  packGltf(doc, compress);
  const io = await getIO();
  return io.writeBinary(doc);
}
