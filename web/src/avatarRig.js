// The avatar rig: loads a glTF/GLB avatar with ARKit-named morph targets and drives it from
// aumotion's 24 action units and head pose (three.js).
//
//   const rig = await loadAvatar('/avatars/aumotion-head.glb');
//   scene.add(rig.object3d);
//   rig.frame(camera);                                  // a camera looking at the face, front-on
//   // per frame (no allocation, well under 0.1 ms):
//   rig.apply(result.aus, result.pose);                 // Float32Array(24) 0..1 | null, HeadPose | null
//
// Conventions. The avatar faces +z (toward a viewer on +z), +y up, and its own left is +x: the
// shared ARKit heads and the default avatar are authored that way. The pose is the rotation of the
// subject's head as the camera sees it (frontal = identity, see HeadPose in faceTracker.js); applied
// unchanged it makes a "puppet": when the subject turns to their own left, the avatar turns to its
// own left, and its Left morph targets take the subject's Left AUs. In `mirror` mode the avatar
// behaves like the subject's reflection: Left/Right AUs are swapped (MIRRORED_AU) and the rotation
// is reflected in the x = 0 plane (quaternion (x, y, z, w) -> (x, -y, -z, w): yaw and roll negate).
//
// Which node turns. Skinned avatars: the best-ranked, shallowest bone by headNodeRank (a `Head`
// bone beats a `Neck`; `HeadTop_End`-style tips are never chosen); the whole rotation goes to that
// one bone. Unskinned avatars: the best-ranked, shallowest node that holds a mesh (the default
// avatar's `Head`, whose origin is the neck pivot), else the glTF scene root. The rotation is
// expressed in the avatar's root frame (whatever the node's local axes) about a pivot: the node's
// origin, unless that origin lies outside the head's bounding box (e.g. a head exported with its
// origin at a body's feet), in which case an estimated neck pivot is used (box centre in x and z,
// a quarter of the way up from the bottom).
import { Box3, Euler, Group, Matrix4, Quaternion, Vector3 } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { MeshoptDecoder } from 'three/examples/jsm/libs/meshopt_decoder.module.js';
import { AU_NAMES } from './auNames.js';
import { AvatarError } from './avatarError.js';
import { MIRRORED_AU, headNodeRank, resolveMorphTargets } from './avatarMorphNames.js';

export const DEFAULT_MAX_AVATAR_BYTES = 64 * 1024 * 1024;

// AvatarError(message, code) is shared with the glTF animation exporter (./avatarError.js). Codes:
// TOO_LARGE, NOT_GLTF, PARSE, NO_MESH, NO_MORPH_TARGETS, and FETCH here (a URL that cannot be downloaded).
export { AvatarError };

const fail = (code, message, cause) => {
  const err = new AvatarError(message, code);
  if (cause !== undefined) err.cause = cause;
  return err;
};

const MB = (n) => (n < 10 * 1024 ? `${n} bytes` : `${(n / 1024 / 1024).toFixed(n < 1024 * 1024 ? 2 : 1)} MB`);

/**
 * Loads an avatar and binds it.
 * @param {string|URL|ArrayBuffer|ArrayBufferView|Blob} source a URL, the file's bytes, or a Blob/File
 * @param {{ maxBytes?: number, mirror?: boolean }} [options]
 * @returns {Promise<AvatarRig>}
 * @throws {AvatarError}
 */
export async function loadAvatar(source, { maxBytes = DEFAULT_MAX_AVATAR_BYTES, mirror = false } = {}) {
  const { bytes, basePath, label } = await readSource(source, maxBytes);
  const kind = sniffGltf(bytes, label);
  await MeshoptDecoder.ready;
  const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
  const buffer = bytes.byteOffset === 0 && bytes.byteLength === bytes.buffer.byteLength ? bytes.buffer : bytes.slice().buffer;
  let gltf;
  try {
    gltf = await loader.parseAsync(buffer, basePath);
  } catch (err) {
    const reason = String(err?.message ?? err).replace(/^THREE\.GLTFLoader:\s*/, '');
    throw fail('PARSE', `${label} looks like a ${kind === 'glb' ? 'GLB' : 'glTF'} file but could not be read: ${reason}`, err);
  }
  const scene = gltf.scene ?? gltf.scenes?.[0];
  if (!scene) throw fail('NO_MESH', `${label} has no scene, so there is no avatar to show.`);
  const rig = new AvatarRig(scene, { mirror, label });
  rig.sourceBytes = bytes; // the file as read (within maxBytes), for exporters: no second download
  return rig;
}

async function readSource(source, maxBytes) {
  const tooLarge = (size, label, atLeast = false) => fail('TOO_LARGE', `${label} is ${atLeast ? 'over ' : ''}${MB(atLeast ? maxBytes : size)}; avatars are limited to ${MB(maxBytes)}.`);
  if (typeof source === 'string' || source instanceof URL) {
    const url = String(source);
    const file = url.split(/[?#]/)[0].split('/').pop() || url;
    let name = file;
    try { name = decodeURIComponent(file); } catch { /* keep it encoded */ }
    const label = `The avatar "${name}"`;
    let res;
    try {
      res = await fetch(url);
    } catch (err) {
      throw fail('FETCH', `${label} could not be downloaded (${err?.message ?? err}).`, err);
    }
    if (!res.ok) throw fail('FETCH', `${label} could not be downloaded (HTTP ${res.status}${res.statusText ? ' ' + res.statusText : ''}).`);
    const declared = Number(res.headers.get('content-length'));
    if (declared > maxBytes) {
      res.body?.cancel?.();
      throw tooLarge(declared, label);
    }
    const bytes = await readLimited(res, maxBytes, (size) => tooLarge(size, label, true));
    return { bytes, basePath: url.slice(0, url.split(/[?#]/)[0].lastIndexOf('/') + 1), label };
  }
  if (source instanceof ArrayBuffer) {
    if (source.byteLength > maxBytes) throw tooLarge(source.byteLength, 'The avatar file');
    return { bytes: new Uint8Array(source), basePath: '', label: 'The avatar file' };
  }
  if (ArrayBuffer.isView(source)) {
    if (source.byteLength > maxBytes) throw tooLarge(source.byteLength, 'The avatar file');
    return { bytes: new Uint8Array(source.buffer, source.byteOffset, source.byteLength), basePath: '', label: 'The avatar file' };
  }
  if (source && typeof source.arrayBuffer === 'function' && typeof source.size === 'number') {
    const label = source.name ? `The avatar "${source.name}"` : 'The avatar file';
    if (source.size > maxBytes) throw tooLarge(source.size, label);
    return { bytes: new Uint8Array(await source.arrayBuffer()), basePath: '', label };
  }
  throw new TypeError('loadAvatar: source must be a URL, an ArrayBuffer/Uint8Array, or a Blob/File');
}

// Reads a response body, giving up as soon as it passes maxBytes (servers may omit Content-Length).
async function readLimited(res, maxBytes, tooLarge) {
  if (!res.body?.getReader) {
    const bytes = new Uint8Array(await res.arrayBuffer());
    if (bytes.byteLength > maxBytes) throw tooLarge(bytes.byteLength);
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
      throw tooLarge(total);
    }
    chunks.push(value);
  }
  if (chunks.length === 1) return chunks[0];
  const bytes = new Uint8Array(total);
  let at = 0;
  for (const c of chunks) { bytes.set(c, at); at += c.byteLength; }
  return bytes;
}

const SIGNATURES = [
  [[0x89, 0x50, 0x4e, 0x47], 'a PNG image'], [[0xff, 0xd8, 0xff], 'a JPEG image'], [[0x50, 0x4b, 0x03, 0x04], 'a ZIP archive'],
  [[0x47, 0x49, 0x46, 0x38], 'a GIF image'], [[0x25, 0x50, 0x44, 0x46], 'a PDF document'],
];

/** 'glb' | 'gltf', or throws NOT_GLTF: checked before the loader sees the bytes. */
function sniffGltf(bytes, label) {
  const notGltf = (what) => fail('NOT_GLTF', `${label} is not a glTF 3D model (.glb or .gltf)${what ? `: it ${what}` : ''}. Export the avatar as glTF 2.0 with its blend shapes (morph targets).`);
  if (bytes.byteLength === 0) throw notGltf('is empty');
  if (bytes.byteLength >= 4 && bytes[0] === 0x67 && bytes[1] === 0x6c && bytes[2] === 0x54 && bytes[3] === 0x46) {
    if (bytes.byteLength < 20) throw notGltf('is a truncated GLB file');
    const declared = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength).getUint32(8, true);
    if (declared > bytes.byteLength) {
      throw fail('PARSE', `${label} is a truncated GLB file: its header says ${declared} bytes, but the file has only ${bytes.byteLength}. Download or export it again.`);
    }
    return 'glb';
  }
  for (const [sig, what] of SIGNATURES) if (sig.every((b, i) => bytes[i] === b)) throw notGltf(`looks like ${what}`);
  const head = new TextDecoder().decode(bytes.subarray(0, 32));
  if (head.startsWith('Kaydara FBX Binary') || /^; FBX/.test(head)) throw notGltf('is an FBX file (convert it to glTF, e.g. with Blender)');
  let i = bytes[0] === 0xef && bytes[1] === 0xbb && bytes[2] === 0xbf ? 3 : 0;
  while (i < bytes.length && (bytes[i] === 0x20 || bytes[i] === 0x09 || bytes[i] === 0x0a || bytes[i] === 0x0d)) i++;
  if (bytes[i] !== 0x7b /* { */) {
    if (/^(v|vn|vt|o|g|mtllib|#)\s/m.test(head)) throw notGltf('looks like an OBJ file, which has no blend shapes');
    throw notGltf('');
  }
  let json;
  try {
    json = JSON.parse(new TextDecoder().decode(bytes));
  } catch {
    throw notGltf('is not valid JSON');
  }
  if (!json || typeof json.asset !== 'object') throw notGltf('is JSON without a glTF "asset" field');
  return 'gltf';
}

// Whether a morph target moves any vertex (empty targets are reported as missing, not bound).
function targetMoves(geometry, index) {
  const attr = geometry.morphAttributes?.position?.[index];
  if (!attr) return false;
  if (attr.isInterleavedBufferAttribute) {
    for (let i = 0; i < attr.count; i++) if (attr.getX(i) !== 0 || attr.getY(i) !== 0 || attr.getZ(i) !== 0) return true;
    return false;
  }
  const a = attr.array;
  if (!geometry.morphTargetsRelative) return true; // absolute targets: assume they differ
  for (let i = 0; i < a.length; i++) if (a[i] !== 0) return true;
  return false;
}

const _q = new Quaternion();
const _m = new Matrix4();
const _euler = new Euler(0, 0, 0, 'YXZ');
const DEG = Math.PI / 180;

/**
 * @typedef {object} MorphBinding
 * @property {string} au        the AU id
 * @property {import('three').Mesh} mesh
 * @property {number} target    morph-target index in that mesh
 * @property {string} name      the target's name
 */

/** An avatar bound to aumotion's AUs and head pose. Made by loadAvatar(), or from a loaded scene. */
export class AvatarRig {
  /**
   * Binds an already loaded three.js scene (e.g. `gltf.scene`). The scene is placed under `object3d`.
   * @param {import('three').Object3D} scene
   * @param {{ mirror?: boolean, label?: string }} [options]
   * @throws {AvatarError} NO_MESH, NO_MORPH_TARGETS
   */
  constructor(scene, { mirror = false, label = 'The avatar' } = {}) {
    /** @type {Uint8Array|null} the glTF bytes loadAvatar read (null when built from a scene) */
    this.sourceBytes = null;
    /** The root to add to a three.js scene (move/scale it freely; the pose is applied inside it). */
    this.object3d = new Group();
    this.object3d.name = 'aumotion-avatar';
    this.object3d.add(scene);
    this.object3d.updateMatrixWorld(true);
    /** @type {readonly string[]} */
    this.auNames = AU_NAMES;
    /** @type {boolean} swap Left/Right AUs and reflect the pose (a mirror image of the subject) */
    this.mirror = mirror;

    const allMeshes = [];
    scene.traverse((o) => { if (o.isMesh) allMeshes.push(o); });
    if (allMeshes.length === 0) throw fail('NO_MESH', `${label} has no mesh: there is nothing to show.`);

    // Morph-target binding, flattened for apply().
    /** @type {import('three').Mesh[]} meshes with at least one bound target */
    this.meshes = [];
    /** @type {MorphBinding[]} */
    this.bindings = [];
    const allNames = new Set();
    const emptyNamed = new Set();
    for (const mesh of allMeshes) {
      const dict = mesh.morphTargetDictionary;
      if (!mesh.morphTargetInfluences?.length || !dict) continue;
      const names = [];
      for (const name of Object.keys(dict)) names[dict[name]] = name;
      names.forEach((n) => allNames.add(n));
      const byAu = resolveMorphTargets(names);
      let bound = false;
      byAu.forEach((targets, au) => {
        for (const t of targets) {
          if (!targetMoves(mesh.geometry, t)) { emptyNamed.add(AU_NAMES[au]); continue; }
          this.bindings.push({ au: AU_NAMES[au], mesh, target: t, name: names[t] });
          bound = true;
        }
      });
      if (bound) this.meshes.push(mesh);
    }
    const boundAus = new Set(this.bindings.map((b) => b.au));
    /** @type {string[]} AU ids this avatar can show */
    this.supported = AU_NAMES.filter((id) => boundAus.has(id));
    /** @type {string[]} AU ids it cannot show (no target of that name, or only targets that move nothing) */
    this.missing = AU_NAMES.filter((id) => !boundAus.has(id));
    if (this.supported.length === 0) throw noMorphError(label, allNames, emptyNamed);

    const n = this.bindings.length;
    this._influences = this.meshes.map((m) => m.morphTargetInfluences);
    this._meshOf = new Uint16Array(n);
    this._targetOf = new Uint16Array(n);
    this._auOf = new Uint8Array(n);
    this._auOfMirrored = new Uint8Array(n);
    this.bindings.forEach((b, k) => {
      const au = AU_NAMES.indexOf(b.au);
      this._meshOf[k] = this.meshes.indexOf(b.mesh);
      this._targetOf[k] = b.target;
      this._auOf[k] = au;
      this._auOfMirrored[k] = MIRRORED_AU[au];
    });

    this._setupHead(scene, allMeshes);
    this._pose = false;
  }

  _setupHead(scene, allMeshes) {
    const skinned = allMeshes.some((m) => m.isSkinnedMesh);
    let best = null, bestRank = 0, bestDepth = Infinity;
    const visit = (o, depth) => {
      const eligible = skinned ? o.isBone : o !== scene && hasMesh(o);
      const rank = eligible ? headNodeRank(o.name) : 0;
      if (rank > bestRank || (rank > 0 && rank === bestRank && depth < bestDepth)) { best = o; bestRank = rank; bestDepth = depth; }
      for (const c of o.children) visit(c, depth + 1);
    };
    visit(scene, 0);
    /** @type {import('three').Object3D} the node the head pose rotates */
    this.headNode = best ?? scene;

    // The head's bounding box in the root frame, at rest.
    const box = new Box3();
    if (this.headNode.isBone) {
      const bones = new Set();
      this.headNode.traverse((o) => bones.add(o));
      for (const mesh of allMeshes) if (mesh.isSkinnedMesh) expandBySkinnedVertices(box, mesh, bones);
    } else {
      this.headNode.traverse((o) => { if (o.isMesh) box.expandByObject(o, true); });
    }
    if (box.isEmpty()) for (const m of allMeshes) box.expandByObject(m, true);
    /** @type {Box3} the head at rest, in the coordinates of `object3d` */
    this.headBox = box;

    const origin = new Vector3().setFromMatrixPosition(this.headNode.matrixWorld);
    const size = box.getSize(new Vector3());
    const roomy = box.clone().expandByVector(size.clone().multiplyScalar(0.25));
    /** @type {Vector3} the point the head turns about, in the coordinates of `object3d` */
    this.pivot = this.headNode.isBone || roomy.containsPoint(origin)
      ? origin
      : new Vector3((box.min.x + box.max.x) / 2, box.min.y + 0.25 * size.y, (box.min.z + box.max.z) / 2);

    // local' = parentRoot^-1 * T(p) * R * T(-p) * parentRoot * restLocal  =  A * R * B
    const node = this.headNode;
    node.updateMatrix();
    const parentRoot = node.parent.matrixWorld.clone(); // object3d is at identity while binding
    this._rest = { position: node.position.clone(), quaternion: node.quaternion.clone(), scale: node.scale.clone() };
    this._A = parentRoot.clone().invert().multiply(new Matrix4().makeTranslation(this.pivot.x, this.pivot.y, this.pivot.z));
    this._B = new Matrix4().makeTranslation(-this.pivot.x, -this.pivot.y, -this.pivot.z).multiply(parentRoot).multiply(node.matrix);
  }

  /** The centre of `headBox` (root frame). */
  get headCenter() { return this.headBox.getCenter(new Vector3()); }

  /**
   * The face at rest, in the coordinates of `object3d`: the box of the vertices that the bound
   * morph targets move (by more than a tenth of each target's largest displacement; computed on
   * first use). Falls back to `headBox`.
   * @type {Box3}
   */
  get faceBox() {
    if (this._faceBox) return this._faceBox;
    const box = new Box3(), v = new Vector3(), toRoot = new Matrix4();
    this.object3d.updateMatrixWorld(true);
    const rootInv = this.object3d.matrixWorld.clone().invert();
    for (const b of this.bindings) {
      const geo = b.mesh.geometry, pos = geo.getAttribute('position'), t = geo.morphAttributes.position[b.target];
      toRoot.multiplyMatrices(rootInv, b.mesh.matrixWorld);
      let max2 = 0;
      for (let i = 0; i < t.count; i++) max2 = Math.max(max2, v.fromBufferAttribute(t, i).lengthSq());
      for (let i = 0; i < t.count; i++) {
        if (geo.morphTargetsRelative && v.fromBufferAttribute(t, i).lengthSq() <= max2 * 0.01) continue;
        box.expandByPoint(v.fromBufferAttribute(pos, i).applyMatrix4(toRoot));
      }
    }
    this._faceBox = box.isEmpty() ? this.headBox.clone() : box;
    return this._faceBox;
  }

  /**
   * Sets the AUs and head pose for one frame. Allocates nothing.
   * @param {ArrayLike<number>|null} aus 24 values in AU_NAMES order, 0..1 (clamped; NaN -> 0); null = neutral
   * @param {import('./faceTracker.js').HeadPose|{quaternion?: ArrayLike<number>, yawPitchRoll?: ArrayLike<number>, ok?: boolean}|null} pose
   *   null or `ok === false` = the rest pose
   */
  apply(aus, pose) {
    const infl = this._influences, meshOf = this._meshOf, targetOf = this._targetOf, n = meshOf.length;
    if (aus) {
      const src = this.mirror ? this._auOfMirrored : this._auOf;
      for (let k = 0; k < n; k++) {
        const v = aus[src[k]];
        infl[meshOf[k]][targetOf[k]] = v > 0 ? (v < 1 ? v : 1) : 0;
      }
    } else {
      for (let k = 0; k < n; k++) infl[meshOf[k]][targetOf[k]] = 0;
    }
    this._applyPose(pose);
  }

  _applyPose(pose) {
    if (!pose || pose.ok === false) return this._restPose();
    let x, y, z, w;
    const q = pose.quaternion;
    if (q) {
      x = q[0]; y = q[1]; z = q[2]; w = q[3];
    } else if (pose.yawPitchRoll) {
      const a = pose.yawPitchRoll;
      _q.setFromEuler(_euler.set(-a[1] * DEG, a[0] * DEG, a[2] * DEG, 'YXZ'));
      x = _q.x; y = _q.y; z = _q.z; w = _q.w;
    } else {
      return this._restPose();
    }
    if (this.mirror) { y = -y; z = -z; }
    const len = Math.hypot(x, y, z, w);
    if (!(len > 1e-6)) return this._restPose();
    _q.set(x / len, y / len, z / len, w / len);
    _m.makeRotationFromQuaternion(_q).premultiply(this._A).multiply(this._B);
    const node = this.headNode;
    _m.decompose(node.position, node.quaternion, node.scale);
    this._pose = true;
  }

  _restPose() {
    if (!this._pose) return;
    const node = this.headNode, r = this._rest;
    node.position.copy(r.position);
    node.quaternion.copy(r.quaternion);
    node.scale.copy(r.scale);
    this._pose = false;
  }

  /** Neutral face, head at rest. */
  reset() {
    this._pose = true;
    this.apply(null, null);
  }

  /**
   * Points a camera at the face, front-on (along the avatar's +z), so that the framed box fills
   * `fill` of the view's height or width: 'portrait' (default) = `faceBox` up to the top of the
   * head (chin to crown), 'face' = `faceBox`, 'head' = `headBox`. Uses the rest pose.
   * @param {import('three').PerspectiveCamera|import('three').OrthographicCamera} camera
   * @param {{ fill?: number, box?: 'portrait'|'face'|'head' }} [options]
   * @returns the camera
   */
  frame(camera, { fill = 0.85, box: which = 'portrait' } = {}) {
    this.object3d.updateWorldMatrix(true, false);
    const world = this.object3d.matrixWorld;
    const local = which === 'head' ? this.headBox.clone() : this.faceBox.clone();
    if (which === 'portrait') local.max.y = Math.max(local.max.y, this.headBox.max.y);
    const box = local.applyMatrix4(world);
    const center = box.getCenter(new Vector3()), size = box.getSize(new Vector3());
    const forward = new Vector3(0, 0, 1).transformDirection(world);
    const up = new Vector3(0, 1, 0).transformDirection(world);
    const aspect = camera.isPerspectiveCamera ? camera.aspect : (camera.right - camera.left) / (camera.top - camera.bottom);
    const height = Math.max(size.y, size.x / aspect) / fill;
    const headSize = this.headBox.getSize(new Vector3()).multiplyScalar(this.object3d.getWorldScale(new Vector3()).x);
    const extent = Math.max(size.x, size.y, size.z, headSize.x, headSize.y, headSize.z);
    let dist;
    if (camera.isPerspectiveCamera) {
      dist = height / 2 / Math.tan((camera.fov * DEG) / 2) + size.z / 2;
    } else {
      dist = extent * 2;
      const cx = (camera.left + camera.right) / 2, cy = (camera.top + camera.bottom) / 2;
      camera.top = cy + height / 2; camera.bottom = cy - height / 2;
      camera.left = cx - (height * aspect) / 2; camera.right = cx + (height * aspect) / 2;
      camera.zoom = 1;
    }
    camera.position.copy(center).addScaledVector(forward, dist);
    camera.up.copy(up);
    camera.lookAt(center);
    camera.near = Math.max(dist - extent * 2, dist / 100);
    camera.far = dist + extent * 2;
    camera.updateProjectionMatrix();
    camera.updateMatrixWorld();
    return camera;
  }

  /** Frees the avatar's geometries, materials and textures and detaches it. The rig is unusable after. */
  dispose() {
    const textures = new Set();
    this.object3d.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
      if (o.skeleton) o.skeleton.dispose();
      const mats = Array.isArray(o.material) ? o.material : o.material ? [o.material] : [];
      for (const mat of mats) {
        for (const value of Object.values(mat)) if (value?.isTexture) textures.add(value);
        mat.dispose();
      }
    });
    for (const t of textures) t.dispose();
    this.object3d.removeFromParent();
    this._influences = [];
    this._meshOf = this._targetOf = new Uint16Array(0);
  }
}

function hasMesh(o) {
  let found = false;
  o.traverse((c) => { if (c.isMesh) found = true; });
  return found;
}

// Expands `box` by the rest positions of the vertices whose strongest joint is in `bones`.
function expandBySkinnedVertices(box, mesh, bones) {
  const pos = mesh.geometry.getAttribute('position');
  const idx = mesh.geometry.getAttribute('skinIndex'), wt = mesh.geometry.getAttribute('skinWeight');
  if (!pos || !idx || !wt) return;
  const joints = mesh.skeleton.bones.map((b) => bones.has(b));
  const v = new Vector3();
  for (let i = 0; i < pos.count; i++) {
    let best = 0, bestW = -1;
    for (let c = 0; c < 4; c++) { const w = wt.getComponent(i, c); if (w > bestW) { bestW = w; best = idx.getComponent(i, c); } }
    if (!joints[best]) continue;
    box.expandByPoint(v.fromBufferAttribute(pos, i).applyMatrix4(mesh.matrixWorld));
  }
}

function noMorphError(label, allNames, emptyNamed) {
  const looked = 'ARKit blend-shape names such as eyeBlinkLeft, eyeBlinkRight, jawOpen, mouthSmileLeft, browOuterUpLeft, cheekPuff '
    + '(also with _L/_R suffixes, any capitalisation, or a prefix like "blendShape1.")';
  if (allNames.size === 0) {
    return fail('NO_MORPH_TARGETS', `${label} has no morph targets (blend shapes), so its face cannot move. aumotion needs ${looked}.`);
  }
  if (emptyNamed.size) {
    return fail('NO_MORPH_TARGETS', `${label} has morph targets named for facial expressions (${[...emptyNamed].slice(0, 6).join(', ')}), but they do not move any vertex.`);
  }
  const some = [...allNames].slice(0, 8).map((s) => `"${s}"`).join(', ');
  return fail('NO_MORPH_TARGETS', `None of the avatar's ${allNames.size} morph targets (${some}${allNames.size > 8 ? ', …' : ''}) is one aumotion can drive. It looked for ${looked}.`);
}

