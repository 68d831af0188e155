// Bakes a track (per-frame AUs + head pose) into a VRM Animation: a .vrma, the glTF with the
// `VRMC_vrm_animation` 1.0 extension that any VRM app (UniVRM, three-vrm's
// @pixiv/three-vrm-animation, VRM Posing Desktop, …) retargets onto any VRM 0.x / 1.0 avatar.
// Written here on gltf-transform (no three.js, no avatar needed: browser, worker and Node alike).
//
// What the file holds:
//   - a humanoid skeleton in the VRM T-pose (the .vrma's own rest pose: every node unrotated,
//     facing +z, the model's left at +x): the bones VRM 1.0 requires (hips, spine, head, upper/lower
//     arms, hands, upper/lower legs, feet) plus the neck; only `neck` and `head` are animated, with
//     the head pose split as the VRM rig splits it (vrmRig.js: the neck takes NECK_SHARE of the turn,
//     the head the rest, about the same axis). As the rig, the pose is the subject's head as the
//     camera sees it (a puppet), reflected in `mirror` mode;
//   - one node per expression whose translation.x is the weight (the spec's encoding):
//     `expressions.preset`: blink, blinkLeft, blinkRight, aa, ih, ou, ee, oh, happy, angry, sad,
//     relaxed, surprised, from the AUs through the one mapping (vrmExpressionMap.js), computed as
//     for a model that has all thirteen (the file is retargeted to models it does not know);
//     `expressions.custom`: the ARKit "perfect sync" shapes (eyeBlinkLeft, jawOpen, …, the unsided
//     AUs ARKit splits written as both sides: mouthFrownLeft + mouthFrownRight, …), the AU's value.
//     A player applies the ones the target VRM has (three-vrm matches names exactly) and ignores
//     the rest. A model with both presets and perfect-sync expressions bound to the same morph
//     targets gets both (the rig would drive one): `expressions: 'presets'` or `'perfectSync'`
//     writes one kind only.
//   - one Animation, one key per track frame (LINEAR), times from the track (faceGaps.js frameTimes),
//     face gaps filled as for the .glb (faceGaps.js: hold, then ease to neutral).
//
//   const vrma = await exportAnimationVrma({ frames: doc.frames, fps: doc.source.fps });
import { Document, Extension, Logger, WebIO } from '@gltf-transform/core';
import { AU_NAMES, arkitShapesOf } from './auNames.js';
import { AumotionError } from './aumotionError.js';
import { fillFaceGaps, scaleRotation } from './faceGaps.js';
import { addChannel, keyTimes, signContinuous } from './gltfAnimation.js';
import { NECK_SHARE, VRM_PRESETS, vrmPresetWeights } from './vrmExpressionMap.js';

/** What `expressions` takes: both kinds (default), the VRM presets only, the ARKit-named custom expressions only. */
export const VRMA_EXPRESSIONS = Object.freeze(['all', 'presets', 'perfectSync']);

/** The custom expressions a .vrma carries: the ARKit shape names of the 24 AUs (split AUs as Left + Right). */
export const VRMA_CUSTOM_EXPRESSIONS = Object.freeze(AU_NAMES.flatMap(arkitShapesOf));

// The T-pose (metres, parent-relative translations; no rotations): hips at 0.95 m.
const SKELETON = [
  ['hips', null, [0, 0.95, 0]],
  ['spine', 'hips', [0, 0.1, 0]],
  ['neck', 'spine', [0, 0.45, 0]],
  ['head', 'neck', [0, 0.1, 0]],
  ...['left', 'right'].flatMap((side) => {
    const x = side === 'left' ? 1 : -1;
    return [
      [`${side}UpperArm`, 'spine', [0.18 * x, 0.35, 0]],
      [`${side}LowerArm`, `${side}UpperArm`, [0.28 * x, 0, 0]],
      [`${side}Hand`, `${side}LowerArm`, [0.25 * x, 0, 0]],
      [`${side}UpperLeg`, 'hips', [0.09 * x, -0.05, 0]],
      [`${side}LowerLeg`, `${side}UpperLeg`, [0, -0.42, 0]],
      [`${side}Foot`, `${side}LowerLeg`, [0, -0.42, 0]],
    ];
  }),
];

const ALL_SIDES = { blink: true, blinkSides: true, relaxed: true }; // a model with every preset

/**
 * The root-level `VRMC_vrm_animation` extension (gltf-transform keeps the nodes; this writes the
 * bone and expression maps with their indices in the written file).
 */
class VrmAnimationExtension extends Extension {
  static EXTENSION_NAME = 'VRMC_vrm_animation';
  extensionName = 'VRMC_vrm_animation';
  /** @type {Map<string, import('@gltf-transform/core').Node>} */ bones = new Map();
  /** @type {Map<string, import('@gltf-transform/core').Node>} */ presets = new Map();
  /** @type {Map<string, import('@gltf-transform/core').Node>} */ custom = new Map();

  /** @param {import('@gltf-transform/core').ReaderContext} _context */
  read(_context) { return this; }

  /** @param {import('@gltf-transform/core').WriterContext} context */
  write(context) {
    const index = (node) => ({ node: context.nodeIndexMap.get(node) });
    const map = (m) => Object.fromEntries([...m].map(([name, node]) => [name, index(node)]));
    const expressions = {};
    if (this.presets.size) expressions.preset = map(this.presets);
    if (this.custom.size) expressions.custom = map(this.custom);
    const json = context.jsonDoc.json;
    json.extensions ??= {};
    json.extensions[this.extensionName] = { specVersion: '1.0', humanoid: { humanBones: map(this.bones) }, ...(this.presets.size || this.custom.size ? { expressions } : {}) };
    return this;
  }
}

/**
 * A VRM Animation (.vrma) of a track: the head pose on the humanoid neck and head, the AUs as VRM
 * preset and ARKit-named custom expressions (see the top of this file and docs/API.md "VRM avatars").
 * @param {{ frames: object[], fps?: number, mirror?: boolean, name?: string, expressions?: 'all'|'presets'|'perfectSync' }} opts
 *   `frames`: the `aumotion track` frames (an array or any iterable); `fps`: used for key times when
 *   frame times are missing or not increasing; `mirror`: the avatar as the subject's reflection
 *   (Left/Right AUs swapped, the pose reflected); `name`: the animation's name; `expressions`: which
 *   expressions to write (default 'all': presets and perfect sync).
 * @returns {Promise<Uint8Array>} the .vrma (a GLB)
 * @throws {AumotionError} NO_FRAMES, BAD_OPTION (`expressions`)
 */
export async function exportAnimationVrma({ frames, fps = 0, mirror = false, name = 'aumotion', expressions = 'all' }) {
  if (!VRMA_EXPRESSIONS.includes(expressions)) throw new AumotionError('BAD_OPTION', `expressions takes ${VRMA_EXPRESSIONS.map((e) => `'${e}'`).join(', ')}, not ${JSON.stringify(expressions)}`);
  if (frames && !Array.isArray(frames) && typeof frames[Symbol.iterator] === 'function') frames = Array.from(frames); // e.g. TrackRecording.frames()
  if (!Array.isArray(frames) || !frames.length) throw new AumotionError('NO_FRAMES', 'no frames to export');
  const { times, aus, quaternions } = fillFaceGaps(frames, { fps, mirror });
  const n = times.length;

  const doc = new Document();
  doc.getRoot().getAsset().generator = 'aumotion (vrmaExporter.js)';
  const ext = doc.createExtension(VrmAnimationExtension);
  doc.createBuffer(); // the one buffer every accessor goes in (gltfAnimation.js)
  const scene = doc.createScene(name);
  doc.getRoot().setDefaultScene(scene);
  for (const [bone, parent, t] of SKELETON) {
    const node = doc.createNode(bone).setTranslation(/** @type {[number, number, number]} */ (t));
    if (parent) ext.bones.get(parent).addChild(node);
    else scene.addChild(node);
    ext.bones.set(bone, node);
  }

  const anim = doc.createAnimation(name);
  const input = keyTimes(doc, name, times);
  const channel = (node, path, type, values) => addChannel(doc, anim, input, node, path, values, type);

  // The head pose: neck slerp(1, q, NECK_SHARE), head slerp(1, q, 1 - NECK_SHARE), as the rig.
  for (const [bone, share] of [['neck', NECK_SHARE], ['head', 1 - NECK_SHARE]]) {
    const values = new Float32Array(n * 4), part = new Float32Array(4);
    for (let i = 0; i < n; i++) values.set(scaleRotation(quaternions[i], share, part), i * 4);
    channel(ext.bones.get(bone), 'rotation', 'VEC4', signContinuous(values));
  }

  // Expressions: translation (weight, 0, 0) of one node each, 0..1.
  const clamp = (v) => (v > 0 ? (v < 1 ? v : 1) : 0); // NaN -> 0
  const a = new Float32Array(AU_NAMES.length);
  const presetValues = VRM_PRESETS.map(() => new Float32Array(n * 3));
  const customValues = VRMA_CUSTOM_EXPRESSIONS.map(() => new Float32Array(n * 3));
  const customAu = VRMA_CUSTOM_EXPRESSIONS.map((shape) => AU_NAMES.findIndex((id) => arkitShapesOf(id).includes(shape)));
  const w = new Float32Array(VRM_PRESETS.length);
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < a.length; k++) a[k] = clamp(aus[i][k]);
    vrmPresetWeights(a, w, ALL_SIDES);
    for (let p = 0; p < w.length; p++) presetValues[p][i * 3] = clamp(w[p]);
    for (let c = 0; c < customAu.length; c++) customValues[c][i * 3] = a[customAu[c]];
  }
  const addExpressions = (names, values, into) => names.forEach((expr, k) => {
    const node = doc.createNode(`expression_${expr}`);
    scene.addChild(node);
    into.set(expr, node);
    channel(node, 'translation', 'VEC3', values[k]);
  });
  if (expressions !== 'perfectSync') addExpressions(VRM_PRESETS, presetValues, ext.presets);
  if (expressions !== 'presets') addExpressions(VRMA_CUSTOM_EXPRESSIONS, customValues, ext.custom);

  const io = new WebIO().setLogger(new Logger(Logger.Verbosity.ERROR)).registerExtensions([VrmAnimationExtension]);
  return io.writeBinary(doc);
}
