// The one mapping from aumotion's 24 AUs to the VRM preset expressions, for VRM avatars without
// "perfect sync" (ARKit-named expressions or morph targets): the VRM rig (vrmRig.js) sets these
// weights on three-vrm's expression manager, which applies them with the model's own isBinary and
// override* rules. Documented in docs/API.md ("VRM avatars"). No three.js.
//
// Inputs are the AUs as the avatar shows them (mirror already applied: Left = the avatar's own
// left), clamped to 0..1. VRM's blinkLeft closes the model's own left eye (VRM 1.0 spec), so it takes
// eyeBlinkLeft, as a Left ARKit morph target does.
//
//   blink, blinkLeft, blinkRight  L = eyeBlinkLeft, R = eyeBlinkRight. With blink and both sides:
//                                 blink = min(L, R), blinkLeft = L - blink, blinkRight = R - blink
//                                 (both eyes close smoothly through `blink`, a wink through a side);
//                                 blink only: blink = (L + R) / 2; sides only: blinkLeft = L, blinkRight = R.
//   aa, ih, ou, ee, oh            open = jawOpen, round = mouthPucker,
//                                 wide = max(mean(mouthStretch), mean(mouthSmile) / 2):
//                                 aa = open (1 - round)(1 - wide)   open, relaxed lips
//                                 ee = open (1 - round) wide         open, spread
//                                 ih = (1 - open)(1 - round) wide    nearly closed, spread
//                                 oh = open round                    open, rounded
//                                 ou = (1 - open) round              nearly closed, rounded
//                                 (a bilinear blend: the five sum to at most 1)
//   happy, relaxed                S = mean(mouthSmile), B = mean(eyeBlink): relaxed = S B (a smile
//                                 with the eyes closing), happy = S (1 - B); happy = S without relaxed
//   angry                         (mean(browDown) + noseSneer) / 2
//   sad                           mouthFrown (3 + mean(browDown)) / 4
//   surprised                     (mean(eyeWide) + mean(browOuterUp)) / 2 * (1 + jawOpen) / 2
//
// A preset is driven only when the model has it and none of its KEY AUs (VRM_PRESET_KEYS) already
// drives a perfect-sync expression or morph target: a model with ARKit blinks but no ARKit mouth
// gets its mouth from the visemes and its blinks from the ARKit shapes, never both.
import { AU_NAMES } from './auNames.js';

/**
 * The share of the head pose the humanoid neck takes (the head takes the rest, about the same
 * axis): the VRM rig (vrmRig.js) and the .vrma exporter (vrmaExporter.js) split the pose the same way.
 */
export const NECK_SHARE = 0.4;

/** The presets this mapping drives, in the order of the weights vrmPresetWeights() writes. */
export const VRM_PRESETS = Object.freeze(['blink', 'blinkLeft', 'blinkRight', 'aa', 'ih', 'ou', 'ee', 'oh', 'happy', 'angry', 'sad', 'relaxed', 'surprised']);

const BLINK = ['eyeBlinkLeft', 'eyeBlinkRight'];
const MOUTH = ['jawOpen', 'mouthPucker', 'mouthStretchLeft', 'mouthStretchRight', 'mouthSmileLeft', 'mouthSmileRight'];
const SMILE = ['mouthSmileLeft', 'mouthSmileRight'];

/** The AUs each preset shows (an AU is supported by a VRM avatar when a driven preset shows it; happy and relaxed also read the blinks, to split a smile). */
export const VRM_PRESET_SOURCES = Object.freeze({
  blink: BLINK, blinkLeft: BLINK, blinkRight: BLINK,
  aa: MOUTH, ih: MOUTH, ou: MOUTH, ee: MOUTH, oh: MOUTH,
  happy: SMILE, relaxed: SMILE,
  angry: ['browDownLeft', 'browDownRight', 'noseSneer'],
  sad: ['mouthFrown', 'browDownLeft', 'browDownRight'],
  surprised: ['eyeWideLeft', 'eyeWideRight', 'browOuterUpLeft', 'browOuterUpRight', 'jawOpen'],
});

/** The AUs that, when perfect sync already shows them, turn a preset off. */
export const VRM_PRESET_KEYS = Object.freeze({
  blink: BLINK, blinkLeft: BLINK, blinkRight: BLINK,
  aa: ['jawOpen'], ih: ['jawOpen'], ou: ['jawOpen'], ee: ['jawOpen'], oh: ['jawOpen'],
  happy: SMILE, relaxed: SMILE,
  angry: ['browDownLeft', 'browDownRight', 'noseSneer'],
  sad: ['mouthFrown'],
  surprised: ['eyeWideLeft', 'eyeWideRight', 'browOuterUpLeft', 'browOuterUpRight'],
});

/**
 * @typedef {object} VrmPresetPlan
 * @property {string[]} presets  the presets to drive (model has them, no perfect sync for their key AUs)
 * @property {number[]} index    each one's index in VRM_PRESETS (= in the weights)
 * @property {{ blink: boolean, blinkSides: boolean, relaxed: boolean }} has  what the blink and smile rules use
 * @property {string[]} shows    AU ids these presets show
 */

/**
 * Which presets a model drives.
 * @param {Iterable<string>} available the model's expression names that move something
 * @param {Iterable<string>} perfectSync AU ids already shown by ARKit-named expressions or morph targets
 * @returns {VrmPresetPlan}
 */
export function planVrmPresets(available, perfectSync) {
  const has = new Set(available), synced = new Set(perfectSync);
  const presets = VRM_PRESETS.filter((p) => has.has(p) && !VRM_PRESET_KEYS[p].some((au) => synced.has(au)));
  const driven = new Set(presets);
  const shows = new Set(presets.flatMap((p) => VRM_PRESET_SOURCES[p]));
  return {
    presets,
    index: presets.map((p) => VRM_PRESETS.indexOf(p)),
    has: { blink: driven.has('blink'), blinkSides: driven.has('blinkLeft') && driven.has('blinkRight'), relaxed: driven.has('relaxed') },
    shows: AU_NAMES.filter((au) => shows.has(au) && !synced.has(au)),
  };
}

const at = Object.fromEntries(AU_NAMES.map((id, i) => [id, i]));

/**
 * The preset weights for one frame, in VRM_PRESETS order. Allocates nothing.
 * @param {ArrayLike<number>} a 24 AUs in AU_NAMES order, as the avatar shows them, clamped to 0..1
 * @param {Float32Array} out VRM_PRESETS.length weights (written)
 * @param {VrmPresetPlan['has']} has
 * @returns {Float32Array} out
 */
export function vrmPresetWeights(a, out, has) {
  const L = a[at.eyeBlinkLeft], R = a[at.eyeBlinkRight];
  let blink = 0, left = L, right = R;
  if (has.blink && has.blinkSides) { blink = Math.min(L, R); left = L - blink; right = R - blink; }
  else if (has.blink) { blink = (L + R) / 2; left = right = 0; }
  const open = a[at.jawOpen], round = a[at.mouthPucker];
  const smile = (a[at.mouthSmileLeft] + a[at.mouthSmileRight]) / 2;
  const wide = Math.max((a[at.mouthStretchLeft] + a[at.mouthStretchRight]) / 2, smile / 2);
  const eyesClosed = (L + R) / 2;
  const browDown = (a[at.browDownLeft] + a[at.browDownRight]) / 2;
  out[0] = blink; out[1] = left; out[2] = right;
  out[3] = open * (1 - round) * (1 - wide);   // aa
  out[4] = (1 - open) * (1 - round) * wide;   // ih
  out[5] = (1 - open) * round;                // ou
  out[6] = open * (1 - round) * wide;         // ee
  out[7] = open * round;                      // oh
  out[8] = has.relaxed ? smile * (1 - eyesClosed) : smile; // happy
  out[9] = (browDown + a[at.noseSneer]) / 2;  // angry
  out[10] = (a[at.mouthFrown] * (3 + browDown)) / 4; // sad
  out[11] = smile * eyesClosed;               // relaxed
  out[12] = (((a[at.eyeWideLeft] + a[at.eyeWideRight]) / 2 + (a[at.browOuterUpLeft] + a[at.browOuterUpRight]) / 2) / 2) * ((1 + open) / 2); // surprised
  return out;
}
