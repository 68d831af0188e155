// Bakes a track (per-frame AUs + head pose) into the avatar as a glTF animation: the avatar .glb
// with one Animation: a `weights` channel on every mesh node with AU morph targets (all its targets
// per key, unbound ones 0), and a `rotation` channel on the head node, one key per video frame
// (LINEAR). What is animated is the avatar binding's choice (avatarBinding.js), the same as the
// rig's: the AU morph targets, the head node and its pivot; where the head turns about an estimated
// neck instead of the node's origin, a `translation` channel comes with the rotation.
// Face gaps follow faceGaps.js (hold, then ease to neutral). Browser and Node alike (gltf-transform
// WebIO, bytes in, bytes out). The file is plain core glTF by default (Blender and assimp read no
// meshopt), meshopt-compressed on request (`compress: 'meshopt'`): gltfPackaging.js.
//
//   const glb = await exportAnimationGlb({ avatar: bytes, frames: doc.frames, fps: doc.source.fps });
import { Logger, MathUtils, WebIO, getBounds } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { MeshoptDecoder } from 'meshoptimizer/decoder';
import { MeshoptEncoder } from 'meshoptimizer/encoder';
import { AumotionError } from './aumotionError.js';
import { DEFAULT_AVATAR_URL, MAX_AVATAR_BYTES, bindAvatar, readAvatarSource, sniffGltf, unreadableGltf } from './avatarBinding.js';
import { fillFaceGaps } from './faceGaps.js';
import { addChannel, keyTimes, signContinuous } from './gltfAnimation.js';
import { checkCompression, packGltf } from './gltfPackaging.js';

export { DEFAULT_AVATAR_URL, MAX_AVATAR_BYTES };
export { exportAnimationVrma } from './vrmaExporter.js'; // a VRM avatar's animation: a .vrma (VRMC_vrm_animation)

let ioPromise = null;
function getIO() {
  ioPromise ??= Promise.all([MeshoptDecoder.ready, MeshoptEncoder.ready]).then(() => new WebIO()
    .setLogger(new Logger(Logger.Verbosity.ERROR))
    .registerExtensions(ALL_EXTENSIONS)
    .registerDependencies({ 'meshopt.decoder': MeshoptDecoder, 'meshopt.encoder': MeshoptEncoder }));
  return ioPromise;
}

/**
 * Reads an avatar (a .glb, or a .gltf with embedded buffers) into a gltf-transform Document.
 * @param {import('./avatarBinding.js').AvatarSource} source a URL, the file's bytes, or a Blob/File
 * @param {{ maxBytes?: number }} [options] the size limit (default MAX_AVATAR_BYTES)
 * @returns {Promise<import('@gltf-transform/core').Document>}
 * @throws {AumotionError} FETCH, TOO_LARGE, NOT_GLTF, PARSE (including a truncated .glb), UNSUPPORTED (a VRM: see exportAnimationVrma)
 */
export async function readAvatar(source, { maxBytes } = {}) {
  return (await loadDocument(source, maxBytes)).doc;
}

async function loadDocument(source, maxBytes) {
  const { bytes, label } = await readAvatarSource(source, { maxBytes });
  const { format, json, vrm } = sniffGltf(bytes, label);
  // A VRM read as plain glTF would lose its VRM extensions (humanoid, expressions, MToon): refused.
  if (vrm) {
    throw new AumotionError('UNSUPPORTED', `${label} is a VRM ${vrm === '0' ? '0.x' : '1.0'} avatar: a .glb export would lose its VRM extensions. `
      + 'Export a VRM Animation (.vrma) instead, which any VRM plays (exportAnimationVrma, download(\'vrma\'), `aumotion export -o out.vrma`), '
      + 'or download the take as .json or .csv.');
  }
  const io = await getIO();
  try {
    return { doc: json ? await io.readJSON({ json, resources: {} }) : await io.readBinary(bytes), label };
  } catch (err) {
    throw unreadableGltf(label, format, err);
  }
}

/** The default scene and its nodes, depth first. */
function sceneNodes(doc) {
  const root = doc.getRoot();
  const scene = root.getDefaultScene() ?? root.listScenes()[0];
  const nodes = [];
  const visit = (node) => {
    nodes.push(node);
    node.listChildren().forEach(visit);
  };
  scene?.listChildren().forEach(visit);
  return { scene, nodes };
}

/** Morph target names: gltf-transform's target names (read from mesh.extras.targetNames), else extras. */
function targetNames(mesh) {
  const own = mesh.listPrimitives()[0]?.listTargets().map((t) => t.getName()) ?? [];
  if (own.some(Boolean)) return own;
  const names = mesh.getExtras()?.targetNames ?? mesh.listPrimitives()[0]?.getExtras()?.targetNames;
  return Array.isArray(names) ? names.map(String) : [];
}

// The Document as the binding reads it (an AvatarDescription of avatarBinding.js), with the
// gltf-transform nodes by node index and, by morph-set index, the mesh nodes with their target count.
function describeDocument(doc) {
  const { scene, nodes } = sceneNodes(doc);
  const joints = new Set(doc.getRoot().listSkins().flatMap((s) => s.listJoints()));
  const meshNodes = [], morphSets = [];
  for (const node of nodes) {
    const mesh = node.getMesh();
    const targetCount = Math.max(0, ...(mesh?.listPrimitives().map((p) => p.listTargets().length) ?? []));
    if (!targetCount) continue;
    meshNodes.push({ node, targetCount });
    morphSets.push({ names: targetNames(mesh).slice(0, targetCount), moves: (target) => targetMoves(mesh, target) });
  }
  const index = new Map(nodes.map((node, i) => [node, i]));
  const description = {
    nodes: nodes.map((node) => ({
      name: node.getName(), parent: index.get(node.getParentNode()) ?? -1, mesh: !!node.getMesh(), skinned: !!node.getSkin(), joint: joints.has(node),
    })),
    morphSets,
  };
  return { scene, nodes, meshNodes, description };
}

// Whether morph target `target` moves any vertex in some primitive (empty targets are not driven).
function targetMoves(mesh, target) {
  return mesh.listPrimitives().some((p) => p.listTargets()[target]?.getAttribute('POSITION')?.getArray()?.some((v) => v !== 0));
}

/**
 * What the exporter will animate in an avatar Document: the mesh nodes with AU morph targets (each
 * with its bound targets), and the node(s) carrying the head rotation and the pivot (root frame).
 * @throws {AumotionError} NO_MESH, NO_MORPH_TARGETS
 */
function bindDocument(doc, label) {
  const { scene, nodes, meshNodes, description } = describeDocument(doc);
  const measure = (i) => {
    const node = i < 0 ? null : nodes[i];
    return { origin: node ? node.getWorldTranslation() : [0, 0, 0], box: getBounds(node ?? scene) };
  };
  const binding = bindAvatar(description, { label, measure });
  const meshes = meshNodes.map((m, set) => ({ ...m, morphs: binding.morphs.filter((b) => b.set === set) })).filter((m) => m.morphs.length);
  const heads = binding.head < 0 ? scene.listChildren() : [nodes[binding.head]];
  return { meshes, heads, pivot: binding.pivot, pivotIsOrigin: binding.pivotIsOrigin, supported: binding.supported, missing: binding.missing };
}

/**
 * Summary of an avatar (for messages and checks): bound meshes, the head node names and pivot, and
 * the AUs it can and cannot show. Throws as exportAnimationGlb does for a bad avatar.
 * @param {import('./avatarBinding.js').AvatarSource} [avatar] default: the package's avatar
 * @param {{ maxBytes?: number }} [options] the size limit (default MAX_AVATAR_BYTES)
 */
export async function inspectAvatar(avatar, { maxBytes } = {}) {
  const { doc, label } = await loadDocument(avatar ?? DEFAULT_AVATAR_URL, maxBytes);
  const { meshes, heads, pivot, supported, missing } = bindDocument(doc, label);
  return {
    meshes: meshes.map((m) => ({ name: m.node.getName(), targets: m.targetCount, boundAUs: new Set(m.morphs.map((b) => b.au)).size })),
    head: heads.map((n) => n.getName()),
    pivot,
    supported,
    missing,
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
 * P^-1 T(p) R(q) T(-p) P L (P: parent world, L: rest local), as the rig does.
 */
function poseKeys(node, quaternions, pivot) {
  const P = node.getParentNode()?.getWorldMatrix() ?? translation([0, 0, 0]);
  const A = mul(parentWorldInverse(node), translation(pivot));
  const B = mul(mul(translation(pivot.map((v) => -v)), P), node.getMatrix());
  const rotation = new Float32Array(quaternions.length * 4), position = new Float32Array(quaternions.length * 3);
  const t = [0, 0, 0], r = [0, 0, 0, 1], s = [1, 1, 1];
  quaternions.forEach((q, i) => {
    MathUtils.decompose(mul(mul(A, compose([0, 0, 0], Array.from(q), [1, 1, 1])), B), t, r, s);
    const n = Math.hypot(...r);
    rotation.set(r.map((v) => v / n), i * 4);
    position.set(t, i * 3);
  });
  return { rotation: signContinuous(rotation), position };
}

function weightKeys(mesh, aus) {
  const T = mesh.targetCount;
  const out = new Float32Array(aus.length * T);
  aus.forEach((frame, i) => {
    for (const { target, au } of mesh.morphs) out[i * T + target] = Math.max(out[i * T + target], Math.min(1, frame[au]));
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


/**
 * @param {{ avatar?: import('./avatarBinding.js').AvatarSource, frames: object[], fps?: number, name?: string, mirror?: boolean, maxBytes?: number, compress?: 'none'|'meshopt' }} opts
 *   `avatar`: .glb bytes, a Blob or a URL (default: public/avatars/aumotion-head.glb); `frames`: the
 *   `aumotion track` frames (an array or any iterable); `fps`: used for key times when frame times are missing or not increasing;
 *   `mirror`: the avatar as the subject's reflection; `maxBytes`: the avatar size limit (default MAX_AVATAR_BYTES);
 *   `compress`: 'none' (default: core glTF, no required extension; every glTF tool opens it) or 'meshopt'.
 * @returns {Promise<Uint8Array>} the .glb: the avatar (its own animations removed) + one Animation `name`
 * @throws {AumotionError} UNSUPPORTED for a VRM avatar (its animation is a .vrma: exportAnimationVrma), and as readAvatar and the binding do
 */
export async function exportAnimationGlb({ avatar, frames, fps = 0, name = 'aumotion', mirror = false, maxBytes, compress = 'none' }) {
  checkCompression(compress);
  if (frames && !Array.isArray(frames) && typeof frames[Symbol.iterator] === 'function') frames = Array.from(frames); // e.g. TrackRecording.frames()
  if (!Array.isArray(frames) || !frames.length) throw new AumotionError('NO_FRAMES', 'no frames to export');
  const { doc, label } = await loadDocument(avatar ?? DEFAULT_AVATAR_URL, maxBytes);
  const { meshes, heads, pivot, pivotIsOrigin } = bindDocument(doc, label);
  const { times, aus, quaternions } = fillFaceGaps(frames, { fps, mirror });
  removeAnimations(doc);
  if (!doc.getRoot().listBuffers().length) doc.createBuffer();
  const anim = doc.createAnimation(name);
  const input = keyTimes(doc, name, times);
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
