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
// What the rig drives is the avatar binding's choice (avatarBinding.js: reading the file, the morph
// targets of our AUs, the head node and its pivot), shared with the glTF exporter. This file only
// describes the three.js scene to the binding and then drives it: the AUs and the pose on the
// three.js objects, and framing. The rotation is expressed in the avatar's root frame (whatever the
// node's local axes) about the binding's pivot.
import { Box3, Group, Matrix4, Quaternion, Texture, Vector3 } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { MeshoptDecoder } from 'three/examples/jsm/libs/meshopt_decoder.module.js';
import { AU_NAMES } from './auNames.js';
import { MAX_AVATAR_BYTES, bindAvatar, readAvatarSource, sniffGltf, unreadableGltf } from './avatarBinding.js';
import { MIRRORED_AU } from './avatarMorphNames.js';
import { describeScene, frameCamera, measureNode, movedVertexBox, poseQuaternion } from './avatarScene.js';

export { MAX_AVATAR_BYTES };

/**
 * Loads an avatar and binds it: a glTF/GLB gives an AvatarRig; a VRM (0.x or 1.0, told by its glTF
 * extensions, not its name) a VrmRig (vrmRig.js, with @pixiv/three-vrm, loaded only then). Both
 * have the same surface (apply, frame, mirror, supported, missing, object3d, sourceBytes, dispose).
 * @param {import('./avatarBinding.js').AvatarSource} source a URL, the file's bytes, or a Blob/File
 * @param {{ maxBytes?: number, mirror?: boolean }} [options] `maxBytes`: default MAX_AVATAR_BYTES
 * @returns {Promise<AvatarRig|import('./vrmRig.js').VrmRig>}
 * @throws {import('./aumotionError.js').AumotionError} FETCH, TOO_LARGE, NOT_GLTF, PARSE, NO_MESH, NO_MORPH_TARGETS (glTF only)
 */
export async function loadAvatar(source, { maxBytes = MAX_AVATAR_BYTES, mirror = false } = {}) {
  const { bytes, basePath, label } = await readAvatarSource(source, { maxBytes });
  const { format, vrm } = sniffGltf(bytes, label);
  await MeshoptDecoder.ready;
  const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
  // Node has no image decoding (three's loaders need `self`): textures load as blank ones there.
  if (typeof globalThis.self === 'undefined') loader.register(() => ({ name: 'aumotion_blank_textures', loadTexture: () => Promise.resolve(new Texture()) }));
  const vrmRig = vrm ? await import('./vrmRig.js') : null;
  vrmRig?.registerVrmLoader(loader);
  const buffer = bytes.byteOffset === 0 && bytes.byteLength === bytes.buffer.byteLength ? bytes.buffer : bytes.slice().buffer;
  let gltf;
  try {
    gltf = await loader.parseAsync(buffer, basePath);
  } catch (err) {
    throw unreadableGltf(label, format, err);
  }
  // No scene at all binds as an empty one: the binding's NO_MESH.
  const rig = vrmRig ? vrmRig.createVrmRig(gltf, { mirror, label })
    : new AvatarRig(gltf.scene ?? gltf.scenes?.[0] ?? new Group(), { mirror, label });
  rig.sourceBytes = bytes; // the file as read (within maxBytes), for exporters: no second download
  return rig;
}

const _q = new Quaternion();
const _m = new Matrix4();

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
   * @throws {import('./aumotionError.js').AumotionError} NO_MESH, NO_MORPH_TARGETS
   */
  constructor(scene, { mirror = false, label = 'The avatar' } = {}) {
    /** @type {Uint8Array|null} the glTF bytes loadAvatar read (null when built from a scene) */
    this.sourceBytes = null;
    /** The root to add to a three.js scene (move/scale it freely; the pose is applied inside it). */
    this.object3d = new Group();
    this.object3d.name = 'aumotion-avatar';
    const root = scene.isMesh ? new Group().add(scene) : scene; // the binding looks below the root
    this.object3d.add(root);
    this.object3d.updateMatrixWorld(true);
    /** @type {readonly string[]} */
    this.auNames = AU_NAMES;
    /** @type {boolean} swap Left/Right AUs and reflect the pose (a mirror image of the subject) */
    this.mirror = mirror;

    const { objects, meshes, description } = describeScene(root);
    const skinnedMeshes = objects.filter((o) => o.isSkinnedMesh);
    const binding = bindAvatar(description, { label, measure: (i) => measureNode(i < 0 ? root : objects[i], skinnedMeshes) });

    // Morph-target binding, flattened for apply().
    /** @type {MorphBinding[]} */
    this.bindings = binding.morphs.map((m) => ({ au: AU_NAMES[m.au], mesh: meshes[m.set], target: m.target, name: m.name }));
    /** @type {import('three').Mesh[]} meshes with at least one bound target */
    this.meshes = meshes.filter((mesh) => this.bindings.some((b) => b.mesh === mesh));
    /** @type {string[]} AU ids this avatar can show */
    this.supported = binding.supported;
    /** @type {string[]} AU ids it cannot show (no target of that name, or only targets that move nothing) */
    this.missing = binding.missing;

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

    this._setupHead(binding.head < 0 ? root : objects[binding.head], binding);
    this._pose = false;
  }

  /** The binding's head node, pivot and head box, as three.js objects; the pose maths set up once. */
  _setupHead(node, { pivot, headBox }) {
    /** @type {import('three').Object3D} the node the head pose rotates */
    this.headNode = node;
    /** @type {Box3} the head at rest, in the coordinates of `object3d` */
    this.headBox = new Box3(new Vector3().fromArray(headBox.min), new Vector3().fromArray(headBox.max));
    /** @type {Vector3} the point the head turns about, in the coordinates of `object3d` */
    this.pivot = new Vector3().fromArray(pivot);

    // local' = parentRoot^-1 * T(p) * R * T(-p) * parentRoot * restLocal  =  A * R * B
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
    this._faceBox ??= movedVertexBox(this.object3d, this.bindings) ?? this.headBox.clone();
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
    if (!poseQuaternion(pose, this.mirror, _q)) return this._restPose();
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
  frame(camera, { fill = 0.85, box = 'portrait' } = {}) {
    return frameCamera(camera, this, { fill, box });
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
