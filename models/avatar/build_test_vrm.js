// Builds a small VRM from the default avatar (public/avatars/aumotion-head.glb) for the VRM tests
// on a fresh clone (no third-party VRM needed): the same binary chunk (mesh, morph targets,
// textures) with a JSON chunk that adds
//   - a minimal humanoid: hips (the root `AumotionAvatar`) -> `Spine` -> `Neck` (new nodes)
//     -> `Head` (the avatar's own head node, moved so that it stays where it was), and the arms and
//     legs VRM requires as empty nodes;
//   - expressions bound to its ARKit morph targets: presets blink (both eyeBlink targets),
//     blinkLeft, blinkRight, aa (jawOpen) and happy (both mouthSmile targets), and one ARKit-named
//     custom expression, `cheekPuff`. The other 18 targets stay plain ARKit morph targets.
// So one file exercises all three paths of vrmRig.js: VRM presets (from the mapping in
// vrmExpressionMap.js), a perfect-sync expression, and perfect-sync morph targets.
//
//   node models/avatar/build_test_vrm.js                 # VRM 1.0 (VRMC_vrm) -> build/test-avatars/aumotion-head.vrm
//   node models/avatar/build_test_vrm.js --vrm0          # VRM 0.x (VRM)      -> build/test-avatars/aumotion-head.vrm0.vrm
//   node models/avatar/build_test_vrm.js --out x.vrm
//
// VRM 0.x models face -z: the 0.x file turns the avatar half a turn on a new root node (`Vrm0Root`),
// so a VRM 0.x reader that turns it back (three-vrm's VRMUtils.rotateVRM0) sees it face +z.
// Deterministic (a pure function of the default avatar's bytes): rebuilding gives the same bytes.
// The output goes to build/ (git-ignored); the tests build it in memory with buildTestVrm().
import { mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const ROOT = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
export const DEFAULT_AVATAR = join(ROOT, 'public', 'avatars', 'aumotion-head.glb');

const SPINE_Y = 0.25, NECK_Y = 0.25; // metres: Spine above the root, Neck above the Spine

/**
 * The VRM's bytes.
 * @param {{ version?: '0'|'1', avatar?: Uint8Array }} [options] `avatar`: the default avatar's bytes (read when absent)
 * @returns {Uint8Array}
 */
export function buildTestVrm({ version = '1', avatar = readFileSync(DEFAULT_AVATAR) } = {}) {
  const src = Buffer.from(avatar.buffer, avatar.byteOffset, avatar.byteLength);
  const jsonLength = src.readUInt32LE(12);
  const json = JSON.parse(src.subarray(20, 20 + jsonLength).toString('utf8'));
  const bin = src.subarray(20 + jsonLength); // the BIN chunk, header included, unchanged

  const byName = (name) => json.nodes.findIndex((n) => n.name === name);
  const hips = byName('AumotionAvatar'), head = byName('Head'), face = byName('Face');
  if (hips < 0 || head < 0 || face < 0) throw new Error('build_test_vrm: the default avatar has no AumotionAvatar/Head/Face node');
  const spine = json.nodes.push({ name: 'Spine', translation: [0, SPINE_Y, 0], children: [] }) - 1;
  const neck = json.nodes.push({ name: 'Neck', translation: [0, NECK_Y, 0], children: [head] }) - 1;
  json.nodes[spine].children.push(neck);
  json.nodes[hips].children = json.nodes[hips].children.map((c) => (c === head ? spine : c));
  const t = json.nodes[head].translation ?? [0, 0, 0];
  json.nodes[head].translation = [t[0], t[1] - SPINE_Y - NECK_Y, t[2]];

  const names = json.meshes[json.nodes[face].mesh].extras.targetNames;
  const target = (name) => { const i = names.indexOf(name); if (i < 0) throw new Error(`build_test_vrm: no morph target ${name}`); return i; };
  const EXPRESSIONS = {
    blink: ['eyeBlinkLeft', 'eyeBlinkRight'], blinkLeft: ['eyeBlinkLeft'], blinkRight: ['eyeBlinkRight'],
    aa: ['jawOpen'], happy: ['mouthSmileLeft', 'mouthSmileRight'],
  };
  const CUSTOM = { cheekPuff: ['cheekPuff'] };
  const bones = { hips, spine, neck, head };
  // The limbs a VRM humanoid requires: empty nodes (nothing is skinned to them), arms from the spine, legs from the hips.
  const limb = (parent, side, parts, step) => {
    let at = parent;
    for (const part of parts) {
      const node = json.nodes.push({ name: `${side}${part}`, translation: step(side === 'left' ? 1 : -1) }) - 1;
      (json.nodes[at].children ??= []).push(node);
      bones[`${side}${part}`] = at = node;
    }
  };
  for (const side of ['left', 'right']) {
    limb(spine, side, ['UpperArm', 'LowerArm', 'Hand'], (x) => [0.15 * x, 0.2, 0]);
    limb(hips, side, ['UpperLeg', 'LowerLeg', 'Foot'], (x) => [0.08 * x, -0.3, 0]);
  }
  json.extensionsUsed = [...(json.extensionsUsed ?? []), version === '0' ? 'VRM' : 'VRMC_vrm'];
  json.extensions ??= {};
  if (version === '0') {
    const root = json.nodes.push({ name: 'Vrm0Root', rotation: [0, 1, 0, 0], children: [hips] }) - 1;
    json.scenes[json.scene ?? 0].nodes = json.scenes[json.scene ?? 0].nodes.map((n) => (n === hips ? root : n));
    const mesh = json.nodes[face].mesh;
    const group = (name, presetName, morphs) => ({ name, presetName, isBinary: false, binds: morphs.map((m) => ({ mesh, index: target(m), weight: 100 })), materialValues: [] });
    json.extensions.VRM = {
      specVersion: '0.0',
      exporterVersion: 'aumotion build_test_vrm.js',
      meta: { title: 'aumotion head (test VRM 0.x)', version: '1', author: 'aumotion', licenseName: 'Other', otherLicenseUrl: 'https://github.com/aumotion (see public/avatars/LICENSE.md)', allowedUserName: 'Everyone', violentUssageName: 'Allow', sexualUssageName: 'Allow', commercialUssageName: 'Allow' },
      humanoid: { humanBones: Object.entries(bones).map(([bone, node]) => ({ bone, node, useDefaultValues: true })) },
      blendShapeMaster: {
        blendShapeGroups: [
          group('Blink', 'blink', EXPRESSIONS.blink), group('Blink_L', 'blink_l', EXPRESSIONS.blinkLeft), group('Blink_R', 'blink_r', EXPRESSIONS.blinkRight),
          group('A', 'a', EXPRESSIONS.aa), group('Joy', 'joy', EXPRESSIONS.happy),
          ...Object.entries(CUSTOM).map(([name, morphs]) => group(name, 'unknown', morphs)),
        ],
      },
    };
  } else {
    const expression = (morphs) => ({ morphTargetBinds: morphs.map((m) => ({ node: face, index: target(m), weight: 1 })), isBinary: false, overrideBlink: 'none', overrideLookAt: 'none', overrideMouth: 'none' });
    json.extensions.VRMC_vrm = {
      specVersion: '1.0',
      meta: { name: 'aumotion head (test VRM 1.0)', version: '1', authors: ['aumotion'], licenseUrl: 'https://vrm.dev/licenses/1.0/', avatarPermission: 'everyone', commercialUsage: 'corporation', creditNotation: 'unnecessary', allowRedistribution: true, modification: 'allowModificationRedistribution' },
      humanoid: { humanBones: Object.fromEntries(Object.entries(bones).map(([bone, node]) => [bone, { node }])) },
      expressions: {
        preset: Object.fromEntries(Object.entries(EXPRESSIONS).map(([name, morphs]) => [name, expression(morphs)])),
        custom: Object.fromEntries(Object.entries(CUSTOM).map(([name, morphs]) => [name, expression(morphs)])),
      },
    };
  }
  json.asset = { ...json.asset, generator: `${json.asset.generator ?? ''} + aumotion build_test_vrm.js`.trim() };

  let text = Buffer.from(JSON.stringify(json), 'utf8');
  text = Buffer.concat([text, Buffer.alloc((4 - (text.length % 4)) % 4, 0x20)]);
  const header = Buffer.alloc(20);
  header.write('glTF', 0, 'latin1');
  header.writeUInt32LE(2, 4);
  header.writeUInt32LE(20 + text.length + bin.length, 8);
  header.writeUInt32LE(text.length, 12);
  header.write('JSON', 16, 'latin1');
  return new Uint8Array(Buffer.concat([header, text, bin]));
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  const args = process.argv.slice(2);
  const version = args.includes('--vrm0') ? '0' : '1';
  const at = args.indexOf('--out');
  const out = at >= 0 ? args[at + 1] : join(ROOT, 'build', 'test-avatars', version === '0' ? 'aumotion-head.vrm0.vrm' : 'aumotion-head.vrm');
  mkdirSync(dirname(out), { recursive: true });
  const bytes = buildTestVrm({ version });
  writeFileSync(out, bytes);
  console.log(`${out}: ${bytes.length} bytes (VRM ${version === '0' ? '0.x' : '1.0'})`);
}
