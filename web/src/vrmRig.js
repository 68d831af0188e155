// The VRM rig: drives a VRM avatar (VRM 0.x or 1.0, read by @pixiv/three-vrm) from aumotion's 24
// action units and head pose, with the same surface as AvatarRig (apply, frame, mirror, supported,
// missing, object3d, sourceBytes, dispose). loadAvatar() (avatarRig.js) imports this module, and
// with it three-vrm, only when the file's glTF extensions say VRM.
//
// What moves the face, best first (decided once, by the avatar binding, avatarBinding.js):
//   1. "perfect sync": VRM expressions named like ARKit shapes (`eyeBlinkLeft`, `jawOpen`, VRoid's
//      `EyeBlinkLeft`; names resolved by avatarMorphNames.js), then ARKit-named morph targets that
//      no expression binds;
//   2. the VRM presets (blink, aa…oh, happy, angry, sad, relaxed, surprised) through the one
//      mapping in vrmExpressionMap.js, for the AUs perfect sync does not cover.
// Expression weights are set on three-vrm's expression manager and applied by `vrm.update(dt)`, so
// the model's isBinary and overrideBlink/LookAt/Mouth rules hold. The same update runs the humanoid
// (normalized bones -> raw bones), look-at, node constraints, spring bones and MToon materials.
//
// Head pose: the rotation (as AvatarRig: the subject's head as the camera sees it; reflected in
// `mirror` mode) turns the normalized humanoid neck and head, split NECK_SHARE / (1 - NECK_SHARE)
// about the same axis, so the head ends up turned by the whole pose. VRM 0.x models face -z:
// VRMUtils.rotateVRM0 turns them to face +z like every other avatar, and the pose is carried into
// the VRM scene's frame (q -> S^-1 q S), where three-vrm's normalized bones live.
import { Box3, Group, Quaternion, Vector3 } from 'three';
import { VRMLoaderPlugin, VRMUtils } from '@pixiv/three-vrm';
import { AU_NAMES } from './auNames.js';
import { AumotionError } from './aumotionError.js';
import { bindAvatar } from './avatarBinding.js';
import { MIRRORED_AU } from './avatarMorphNames.js';
import { describeScene, frameCamera, measureNode, movedVertexBox, poseQuaternion } from './avatarScene.js';
import { NECK_SHARE, VRM_PRESETS, planVrmPresets, vrmPresetWeights } from './vrmExpressionMap.js';

/** The share of the head pose the neck takes (the head takes the rest): vrmExpressionMap.js, shared with the .vrma exporter. */
export { NECK_SHARE };

/** Largest time step given to `vrm.update` (s): spring bones stay stable after a pause. */
const MAX_DT = 0.1;

const IDENTITY_AU = AU_NAMES.map((_, i) => i);
const _q = new Quaternion(), _part = new Quaternion(), _id = new Quaternion();

/**
 * Makes a GLTFLoader read VRM extensions (three-vrm's VRMLoaderPlugin: VRM 0.x and VRMC_vrm 1.0,
 * MToon, spring bones, node constraints).
 * @param {import('three/examples/jsm/loaders/GLTFLoader.js').GLTFLoader} loader
 */
export function registerVrmLoader(loader) {
  loader.register((parser) => new VRMLoaderPlugin(parser));
}

/**
 * The rig of a glTF parsed with registerVrmLoader.
 * @param {{ userData?: { vrm?: any } }} gltf
 * @param {{ mirror?: boolean, label?: string }} [options]
 * @returns {VrmRig}
 * @throws {AumotionError} PARSE (VRM extensions that three-vrm could not read: no humanoid), NO_MESH
 */
export function createVrmRig(gltf, { mirror = false, label = 'The avatar' } = {}) {
  const vrm = gltf.userData?.vrm;
  if (!vrm?.humanoid) throw new AumotionError('PARSE', `${label} declares VRM extensions, but they could not be read (a VRM needs a humanoid with a head bone).`);
  return new VrmRig(vrm, { mirror, label });
}

/**
 * @typedef {object} VrmDrive  one thing the rig sets per frame
 * @property {string} source  an AU id (perfect sync) or `preset` (the VRM preset mapping)
 * @property {string} name    the expression or morph target it sets
 * @property {'expression'|'morph'} kind
 */

/** A VRM avatar bound to aumotion's AUs and head pose. Made by loadAvatar() for a .vrm, or from a loaded VRM. */
export class VrmRig {
  /**
   * @param {import('@pixiv/three-vrm').VRM} vrm a VRM from three-vrm's loader plugin
   * @param {{ mirror?: boolean, label?: string }} [options]
   * @throws {AumotionError} NO_MESH
   */
  constructor(vrm, { mirror = false, label = 'The avatar' } = {}) {
    /** The three-vrm VRM. */
    this.vrm = vrm;
    /** @type {'0'|'1'} the VRM version (0.x or 1.0) */
    this.vrmVersion = vrm.meta?.metaVersion === '0' ? '0' : '1';
    /** @type {Uint8Array|null} the file's bytes, as loadAvatar read them */
    this.sourceBytes = null;
    VRMUtils.rotateVRM0(vrm); // VRM 0.x faces -z; every rig faces +z
    /** The root to add to a three.js scene (move/scale it freely; the pose is applied inside it). */
    this.object3d = new Group();
    this.object3d.name = 'aumotion-avatar';
    this.object3d.add(vrm.scene);
    this.object3d.updateMatrixWorld(true);
    /** @type {readonly string[]} */
    this.auNames = AU_NAMES;
    /** @type {boolean} swap Left/Right AUs and reflect the pose (a mirror image of the subject) */
    this.mirror = mirror;

    const expressions = (vrm.expressionManager?.expressions ?? []).filter((e) => e.binds.length > 0);
    const { objects, meshes, description } = describeScene(vrm.scene);
    const owned = ownedMorphTargets(expressions);
    const headBone = vrm.humanoid.getRawBoneNode('head');
    const skinned = objects.filter((o) => o.isSkinnedMesh);
    const binding = bindAvatar({
      nodes: description.nodes,
      // Set 0: the expressions by name; then each mesh's morph targets that no expression binds.
      morphSets: [{ names: expressions.map((e) => e.expressionName) },
        ...description.morphSets.map((set, k) => ({ names: set.names, moves: (t) => !owned.get(meshes[k])?.has(t) && (set.moves?.(t) ?? true) }))],
      head: headBone ? objects.indexOf(headBone) : undefined,
    }, { label, measure: (i) => measureNode(i < 0 ? vrm.scene : objects[i], skinned), morphsRequired: false });

    // Perfect sync: ARKit-named expressions and morph targets.
    this._exprs = []; this._exprAu = []; this._raw = []; this._rawAu = [];
    /** @type {VrmDrive[]} what the rig sets, for inspection */
    this.drives = [];
    for (const m of binding.morphs) {
      if (m.set === 0) {
        this._exprs.push(expressions[m.target]); this._exprAu.push(m.au);
        this.drives.push({ source: AU_NAMES[m.au], name: m.name, kind: 'expression' });
      } else {
        const mesh = meshes[m.set - 1];
        this._raw.push({ mesh, target: m.target, influences: mesh.morphTargetInfluences }); this._rawAu.push(m.au);
        this.drives.push({ source: AU_NAMES[m.au], name: m.name, kind: 'morph' });
      }
    }
    // The presets, for what perfect sync leaves.
    const byName = new Map(expressions.map((e) => [e.expressionName, e]));
    this._plan = planVrmPresets(byName.keys(), binding.supported);
    this._presetExprs = this._plan.presets.map((p) => byName.get(p));
    this._presetIndex = Uint8Array.from(this._plan.index);
    for (const p of this._plan.presets) this.drives.push({ source: 'preset', name: p, kind: 'expression' });
    this._weights = new Float32Array(VRM_PRESETS.length);
    this._a = new Float32Array(AU_NAMES.length);

    const shown = new Set([...binding.supported, ...this._plan.shows]);
    /** @type {string[]} AU ids this avatar can show */
    this.supported = AU_NAMES.filter((id) => shown.has(id));
    /** @type {string[]} AU ids it cannot show */
    this.missing = AU_NAMES.filter((id) => !shown.has(id));
    /** @type {string|null} why the face cannot move at all (no expressions, no ARKit morph targets), else null */
    this.warning = this.supported.length ? null
      : `${label} has no VRM expressions (blink, aa, happy, …) and no ARKit-named morph targets, so its face cannot move; only the head turns.`;

    /** @type {import('three').Mesh[]} meshes whose morph targets the rig moves (through expressions or directly) */
    this.meshes = [...new Set([...this._raw.map((r) => r.mesh), ...[...this._exprs, ...this._presetExprs].flatMap(morphBindsOf).map((b) => b.mesh)])];
    /** @type {import('three').Box3} the head at rest (root frame): the vertices the head bone moves */
    this.headBox = new Box3(new Vector3().fromArray(binding.headBox.min), new Vector3().fromArray(binding.headBox.max));
    /** @type {import('three').Object3D|null} the normalized humanoid head the pose turns */
    this.headNode = vrm.humanoid.getNormalizedBoneNode('head');
    /** @type {import('three').Object3D|null} the normalized neck, which takes NECK_SHARE of the turn */
    this.neckNode = vrm.humanoid.getNormalizedBoneNode('neck');
    // The VRM scene's rotation in the root frame (VRM 0.x: half a turn about y).
    this._scene = vrm.scene.quaternion.clone();
    this._sceneInv = this._scene.clone().invert();
    this._lastTime = -1;
    this._faceBox = null;
  }

  /**
   * The face at rest (root frame): the vertices that the driven expressions' morph targets move;
   * falls back to `headBox`.
   * @type {import('three').Box3}
   */
  get faceBox() {
    if (this._faceBox) return this._faceBox;
    const targets = [...this._raw, ...[...this._exprs, ...this._presetExprs].flatMap(morphBindsOf)];
    this._faceBox = movedVertexBox(this.object3d, targets) ?? this.headBox.clone();
    return this._faceBox;
  }

  /**
   * Sets the AUs and head pose for one frame and updates the VRM (expressions, humanoid, spring
   * bones, materials). Allocates nothing.
   * @param {ArrayLike<number>|null} aus 24 values in AU_NAMES order, 0..1 (clamped; NaN -> 0); null = neutral
   * @param {{ quaternion?: ArrayLike<number>|null, yawPitchRoll?: ArrayLike<number>, ok?: boolean }|null} pose
   *   null or `ok === false` = the rest pose
   * @param {number} [dt] seconds since the last frame, for spring bones (default: measured, at most 0.1)
   */
  apply(aus, pose, dt) {
    const a = this._a;
    if (aus) {
      const src = this.mirror ? MIRRORED_AU : IDENTITY_AU;
      for (let k = 0; k < a.length; k++) { const v = aus[src[k]]; a[k] = v > 0 ? (v < 1 ? v : 1) : 0; }
    } else {
      a.fill(0);
    }
    for (let k = 0; k < this._exprs.length; k++) this._exprs[k].weight = a[this._exprAu[k]];
    for (let k = 0; k < this._raw.length; k++) { const r = this._raw[k]; r.influences[r.target] = a[this._rawAu[k]]; }
    if (this._presetExprs.length) {
      const w = vrmPresetWeights(a, this._weights, this._plan.has);
      for (let k = 0; k < this._presetExprs.length; k++) this._presetExprs[k].weight = w[this._presetIndex[k]];
    }
    this._applyPose(pose);
    this.vrm.update(this._step(dt));
  }

  _step(dt) {
    const now = globalThis.performance?.now() ?? Date.now();
    const measured = this._lastTime < 0 ? 0 : (now - this._lastTime) / 1000;
    this._lastTime = now;
    const step = dt ?? measured;
    return step > 0 ? (step < MAX_DT ? step : MAX_DT) : 0;
  }

  _applyPose(pose) {
    const head = this.headNode, neck = this.neckNode;
    if (!poseQuaternion(pose, this.mirror, _q)) {
      head?.quaternion.identity();
      neck?.quaternion.identity();
      return;
    }
    _q.premultiply(this._sceneInv).multiply(this._scene); // into the VRM scene's frame
    if (neck && head) {
      neck.quaternion.copy(_part.copy(_id).slerp(_q, NECK_SHARE));
      head.quaternion.copy(_part.copy(_id).slerp(_q, 1 - NECK_SHARE));
    } else if (head) {
      head.quaternion.copy(_q);
    }
  }

  /** Neutral face, head at rest. */
  reset() {
    this.apply(null, null, 0);
  }

  /**
   * Points a camera at the face, front-on (along the avatar's +z): as AvatarRig.frame.
   * @param {import('three').PerspectiveCamera|import('three').OrthographicCamera} camera
   * @param {{ fill?: number, box?: 'portrait'|'face'|'head' }} [options]
   * @returns the camera
   */
  frame(camera, { fill = 0.85, box = 'portrait' } = {}) {
    return frameCamera(camera, this, { fill, box });
  }

  /** Frees the avatar's geometries, materials and textures and detaches it. The rig is unusable after. */
  dispose() {
    VRMUtils.deepDispose(this.vrm.scene);
    this.object3d.removeFromParent();
    this._exprs = []; this._raw = []; this._presetExprs = [];
  }
}

// The morph targets an expression's binds set: { mesh, target } for each primitive of each morph bind.
function morphBindsOf(expression) {
  return expression.binds.flatMap((b) => (Array.isArray(b.primitives) && Number.isInteger(b.index) ? b.primitives.map((mesh) => ({ mesh, target: b.index })) : []));
}

// mesh -> the morph-target indices some expression sets (three-vrm zeroes them each update, so the
// rig never writes them directly).
function ownedMorphTargets(expressions) {
  const owned = new Map();
  for (const { mesh, target } of expressions.flatMap(morphBindsOf)) {
    if (!owned.has(mesh)) owned.set(mesh, new Set());
    owned.get(mesh).add(target);
  }
  return owned;
}
