// The avatar rig (web/src/avatarRig.js).
//
// Node: load errors (NOT_GLTF, TOO_LARGE, PARSE, NO_MESH, NO_MORPH_TARGETS) on hand-made glTFs, the
// morph binding, mirror mode, and the head-pose maths on a skinned rig with arbitrary bone axes.
//
// Headless Chromium (WebGL through SwiftShader, tests/browser/avatar-render.html), for the default
// avatar (public/avatars/aumotion-head.glb: required, never skipped) and two third-party ARKit heads
// from ../shared: each of the 24 AUs at 1.0 changes the render in its region of the face, Left AUs
// move the avatar's own left (the viewer's right) and the other side in mirror mode, and the head
// pose turns the documented way. Contact sheets go to tests/output/avatar-contact-<name>.png (the
// renders), avatar-diff-<name>.png (|AU - neutral| x4, the expected region outlined in red) and
// avatar-pose-<name>.png (rest, yaw, mirrored yaw, pitch, roll, mirrored roll). For the default
// avatar, cheekPuff, noseSneer, jawForward, jawLeft/Right and mouthFrown are also checked at 0.5 and
// 1.0 on its morphed vertices (each moves its face region the named way, linearly) and in the render;
// their contact sheet (front and left profile) is avatar-au-strength-aumotion-head.png.
import { test, describe, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import * as THREE from 'three';
import { ROOT, SHARED, SKIP_SHARED } from './helpers/fixtures.js';
import { IMPORT_MAP, SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';
import { AvatarRig, loadAvatar } from '../web/src/avatarRig.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { AU_NAMES, arkitShapesOf } from '../web/src/auNames.js';

const OUT = join(ROOT, 'tests', 'output');
const DEFAULT_AVATAR = join(ROOT, 'public', 'avatars', 'aumotion-head.glb');
const sharedAvatar = (dir, file) => {
  const path = join(SHARED, 'avatars', dir, file);
  return { path, skip: SKIP_CHROMIUM || SKIP_SHARED || (!existsSync(path) && `needs ${path}`) };
};
const AVATARS = [
  { name: 'aumotion-head', url: '/public/avatars/aumotion-head.glb', path: DEFAULT_AVATAR, skip: SKIP_CHROMIUM, required: true },
  { name: 'ict-facekit', url: '/_shared/ict-facekit.glb', ...sharedAvatar('ict-facekit', 'ict_face_arkit.glb') },
  { name: 'makehuman-head', url: '/_shared/makehuman-head.glb', ...sharedAvatar('makehuman-head', 'mh_head_arkit.glb') },
];

// ---------------------------------------------------------------------------------------------
// Hand-made GLBs: one triangle, optionally with morph targets. (GLB rather than JSON with a data:
// URI buffer: three's FileLoader needs ProgressEvent for data URIs, which Node 20 lacks.)
function tinyGltf({ targets = [], mesh = true, external = null } = {}) {
  const pos = new Float32Array([-0.05, 0, 0, 0.05, 0, 0, 0, 0.1, 0.02]);
  const deltas = targets.map((t) => new Float32Array(t.zero ? 9 : [0, 0, 0.01, 0, 0, 0, 0, -0.01, 0]));
  const parts = [pos, ...deltas];
  const bin = Buffer.concat(parts.map((a) => Buffer.from(a.buffer)));
  const bufferViews = parts.map((_, i) => ({ buffer: 0, byteOffset: i * 36, byteLength: 36 }));
  const accessors = parts.map((a, i) => {
    const min = [0, 1, 2].map((c) => Math.min(a[c], a[3 + c], a[6 + c])), max = [0, 1, 2].map((c) => Math.max(a[c], a[3 + c], a[6 + c]));
    return { bufferView: i, componentType: 5126, count: 3, type: 'VEC3', min, max };
  });
  const json = {
    asset: { version: '2.0', generator: 'aumotion test' },
    scene: 0,
    scenes: [{ nodes: [0] }],
    nodes: [{ name: 'Root', children: [1] }, { name: 'Face', ...(mesh ? { mesh: 0 } : {}) }],
    buffers: [{ byteLength: bin.length, ...(external ? { uri: external } : {}) }],
    bufferViews, accessors,
  };
  if (mesh) {
    json.meshes = [{
      name: 'face',
      primitives: [{ attributes: { POSITION: 0 }, ...(targets.length ? { targets: targets.map((_, i) => ({ POSITION: i + 1 })) } : {}) }],
      ...(targets.length ? { extras: { targetNames: targets.map((t) => t.name) } } : {}),
    }];
  }
  return external ? { json: Buffer.from(JSON.stringify(json)), bin } : glb(json, bin);
}

function glb(json, bin) {
  const pad = (b, fill) => Buffer.concat([b, Buffer.alloc((4 - (b.length % 4)) % 4, fill)]);
  const j = pad(Buffer.from(JSON.stringify(json)), 0x20), b = pad(bin, 0);
  const header = Buffer.alloc(12), jh = Buffer.alloc(8), bh = Buffer.alloc(8);
  header.write('glTF', 0, 'latin1'); header.writeUInt32LE(2, 4); header.writeUInt32LE(12 + 8 + j.length + 8 + b.length, 8);
  jh.writeUInt32LE(j.length, 0); jh.write('JSON', 4, 'latin1');
  bh.writeUInt32LE(b.length, 0); bh.write('BIN\0', 4, 'latin1');
  return Buffer.concat([header, jh, j, bh, b]);
}

async function rejects(promise, code, messagePattern) {
  await assert.rejects(promise, (e) => {
    assert.ok(e instanceof AumotionError, `expected an AumotionError, got ${e}`);
    assert.equal(e.code, code, e.message);
    if (messagePattern) assert.match(e.message, messagePattern);
    return true;
  });
}

describe('avatar rig (Node)', () => {
  test('bytes that are not glTF -> NOT_GLTF, checked before the loader', async () => {
    await rejects(loadAvatar(new Uint8Array(0)), 'NOT_GLTF', /empty/);
    await rejects(loadAvatar(Uint8Array.from([0x89, 0x50, 0x4e, 0x47, 13, 10, 26, 10, 0, 0])), 'NOT_GLTF', /PNG image/);
    await rejects(loadAvatar(Buffer.from('Kaydara FBX Binary  \0\x1a\0')), 'NOT_GLTF', /FBX/);
    await rejects(loadAvatar(Buffer.from('v 0 0 0\nv 1 0 0\nf 1 2 3\n')), 'NOT_GLTF', /OBJ/);
    await rejects(loadAvatar(Buffer.from('{"hello": 1}')), 'NOT_GLTF', /asset/);
    await rejects(loadAvatar(Buffer.from('{"asset": ')), 'NOT_GLTF', /not valid JSON/);
    await rejects(loadAvatar(new Uint8Array(1000).map((_, i) => (i * 97 + 13) & 255)), 'NOT_GLTF', /not a glTF 3D model/);
  });

  test('over maxBytes -> TOO_LARGE (bytes, ArrayBuffer, Blob), before parsing', async () => {
    const bytes = tinyGltf({ targets: [{ name: 'jawOpen' }] });
    await rejects(loadAvatar(bytes, { maxBytes: 100 }), 'TOO_LARGE', /limited to/);
    await rejects(loadAvatar(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.length), { maxBytes: 100 }), 'TOO_LARGE');
    await rejects(loadAvatar(new Blob([bytes]), { maxBytes: 100 }), 'TOO_LARGE');
    // the size is checked before the content: not-glTF bytes over the limit are TOO_LARGE
    await rejects(loadAvatar(new Uint8Array(200), { maxBytes: 100 }), 'TOO_LARGE');
  });

  test('a glb header with a broken body -> PARSE with the loader\'s reason', async () => {
    const glb = Buffer.alloc(40);
    glb.write('glTF', 0, 'latin1');
    glb.writeUInt32LE(2, 4);
    glb.writeUInt32LE(40, 8);
    glb.writeUInt32LE(12, 12);
    glb.write('JSON', 16, 'latin1');
    glb.write('{"asset":', 20, 'latin1');
    await rejects(loadAvatar(glb), 'PARSE', /could not be read: .+/);
    await rejects(loadAvatar(Buffer.from(JSON.stringify({ asset: { version: '1.0' } }))), 'PARSE', /1\.0|version/i);
  });

  test('valid glTF without a mesh -> NO_MESH; without (usable) morph targets -> NO_MORPH_TARGETS', async () => {
    await rejects(loadAvatar(tinyGltf({ mesh: false })), 'NO_MESH', /no mesh/);
    await rejects(loadAvatar(tinyGltf()), 'NO_MORPH_TARGETS', /no morph targets.*eyeBlinkLeft/s);
    await rejects(loadAvatar(tinyGltf({ targets: [{ name: 'smile' }, { name: 'blink_both' }] })), 'NO_MORPH_TARGETS', /"smile".*looked for ARKit/s);
    await rejects(loadAvatar(tinyGltf({ targets: [{ name: 'jawOpen', zero: true }] })), 'NO_MORPH_TARGETS', /do not move any vertex/);
    // a three.js scene without morph targets, bound directly
    const plain = new THREE.Group().add(new THREE.Mesh(new THREE.BoxGeometry(), new THREE.MeshBasicMaterial()));
    assert.throws(() => new AvatarRig(plain), (e) => e instanceof AumotionError && e.code === 'NO_MORPH_TARGETS' && /has no morph targets/.test(e.message));
  });

  test('binding: supported/missing reported, Left/Right/unsided names, apply clamps, mirror swaps, reset', async () => {
    const names = ['blendShape1.eyeBlink_L', 'eyeBlink_R', 'jawOpen', 'mouthSmileLeft', 'mouthSmileRight', 'mouthUpperUpLeft', 'mouthUpperUpRight', 'viseme_aa'];
    const rig = await loadAvatar(tinyGltf({ targets: names.map((name) => ({ name })) }));
    assert.deepEqual(rig.supported, ['eyeBlinkLeft', 'eyeBlinkRight', 'jawOpen', 'mouthSmileLeft', 'mouthSmileRight', 'mouthUpperUp']);
    assert.deepEqual(rig.missing, AU_NAMES.filter((id) => !rig.supported.includes(id)));
    assert.equal(rig.meshes.length, 1);
    const infl = rig.meshes[0].morphTargetInfluences;
    const aus = new Float32Array(24);
    const at = (id) => AU_NAMES.indexOf(id);
    aus[at('eyeBlinkLeft')] = 0.8; aus[at('mouthSmileRight')] = 2; aus[at('jawOpen')] = -1; aus[at('mouthUpperUp')] = 0.5;
    infl[7] = 0.25; // a target the rig does not drive keeps its value
    rig.apply(aus, null);
    assert.deepEqual([...infl].map((v) => +v.toFixed(3)), [0.8, 0, 0, 0, 1, 0.5, 0.5, 0.25]);
    rig.mirror = true;
    rig.apply(aus, null);
    assert.deepEqual([...infl].map((v) => +v.toFixed(3)), [0, 0.8, 0, 1, 0, 0.5, 0.5, 0.25]);
    aus[at('jawOpen')] = NaN;
    rig.apply(aus, null);
    assert.equal(infl[2], 0);
    rig.reset();
    assert.deepEqual([...infl], [0, 0, 0, 0, 0, 0, 0, 0.25]);
    rig.dispose();
  });

  test('head pose on a skinned avatar: the Head bone turns by the pose in the root frame, whatever its axes', () => {
    // Bones with arbitrary rest rotations (like an FBX-converted rig), and a parent scaled 0.01.
    const armature = new THREE.Object3D();
    armature.name = 'Armature';
    armature.scale.setScalar(0.01);
    armature.quaternion.setFromEuler(new THREE.Euler(-Math.PI / 2, 0, 0));
    const hips = new THREE.Bone(); hips.name = 'mixamorig:Hips';
    const neck = new THREE.Bone(); neck.name = 'mixamorig:Neck';
    const head = new THREE.Bone(); head.name = 'mixamorig:Head';
    const top = new THREE.Bone(); top.name = 'mixamorig:HeadTop_End';
    hips.position.set(0, 0, 100); hips.quaternion.setFromEuler(new THREE.Euler(0.3, -0.7, 1.1));
    neck.position.set(0, 50, 0); neck.quaternion.setFromEuler(new THREE.Euler(-0.4, 0.2, 0.5));
    head.position.set(0, 10, 0); head.quaternion.setFromEuler(new THREE.Euler(0.9, 1.3, -0.2));
    top.position.set(0, 20, 0);
    armature.add(hips); hips.add(neck); neck.add(head); head.add(top);
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute([-0.1, 1.6, 0, 0.1, 1.6, 0, 0, 1.7, 0.1], 3));
    geo.setAttribute('skinIndex', new THREE.Uint16BufferAttribute([2, 0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0], 4));
    geo.setAttribute('skinWeight', new THREE.Float32BufferAttribute([1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0], 4));
    geo.morphAttributes.position = [new THREE.Float32BufferAttribute([0, 0, 0.01, 0, 0, 0, 0, 0, 0], 3)];
    geo.morphTargetsRelative = true;
    const mesh = new THREE.SkinnedMesh(geo, new THREE.MeshBasicMaterial());
    mesh.name = 'Wolf3D_Head'; // a head-named mesh: must not be picked over the bone
    mesh.updateMorphTargets();
    mesh.morphTargetDictionary = { jawOpen: 0 };
    const root = new THREE.Group();
    root.add(armature, mesh);
    root.updateMatrixWorld(true);
    mesh.bind(new THREE.Skeleton([hips, neck, head, top]));
    const rig = new AvatarRig(root);
    assert.equal(rig.headNode, head);
    rig.object3d.updateMatrixWorld(true);
    const restWorld = head.getWorldQuaternion(new THREE.Quaternion());
    const restPos = head.getWorldPosition(new THREE.Vector3());
    const pivotWorld = rig.pivot.clone();
    assert.ok(pivotWorld.distanceTo(restPos) < 1e-6, 'a bone turns about its own origin');

    // Put the avatar somewhere in a scene: the pose is applied in its own (root) frame.
    rig.object3d.position.set(3, 1, -2);
    rig.object3d.quaternion.setFromEuler(new THREE.Euler(0, 0.8, 0));
    const rootQ = rig.object3d.quaternion.clone();
    const check = (yawPitchRoll, mirror) => {
      const [yaw, pitch, roll] = yawPitchRoll.map((d) => (d * Math.PI) / 180);
      const q = new THREE.Quaternion().setFromEuler(new THREE.Euler(-pitch, yaw, roll, 'YXZ'));
      rig.mirror = mirror;
      rig.apply(null, { quaternion: q.toArray(new Float32Array(4)), ok: true });
      rig.object3d.updateMatrixWorld(true);
      const expectRoot = mirror ? new THREE.Quaternion(q.x, -q.y, -q.z, q.w) : q;
      // world = rootQ * pose * restWorld(root frame)
      const expected = rootQ.clone().multiply(expectRoot).multiply(restWorld);
      const got = head.getWorldQuaternion(new THREE.Quaternion());
      assert.ok(Math.abs(got.dot(expected)) > 1 - 1e-6, `head world rotation for ${yawPitchRoll} mirror=${mirror}`);
      const pos = head.getWorldPosition(new THREE.Vector3());
      assert.ok(pos.distanceTo(restPos.clone().applyQuaternion(rootQ).add(rig.object3d.position)) < 1e-5, 'the head bone stays at the neck');
      assert.ok(Math.abs(head.getWorldScale(new THREE.Vector3()).x - 0.01) < 1e-8, 'scale kept');
      // the same rotation from yawPitchRoll alone
      rig.apply(null, { yawPitchRoll: yawPitchRoll, ok: true });
      rig.object3d.updateMatrixWorld(true);
      assert.ok(Math.abs(head.getWorldQuaternion(new THREE.Quaternion()).dot(expected)) > 1 - 1e-6);
    };
    check([20, 0, 0], false);
    check([20, -10, 15], false);
    check([-35, 12, -8], true);
    // ok === false and null hold the rest pose
    rig.apply(null, { quaternion: new Float32Array([0, 0.5, 0, 0.866]), ok: false });
    rig.object3d.updateMatrixWorld(true);
    assert.ok(Math.abs(head.getWorldQuaternion(new THREE.Quaternion()).dot(rootQ.clone().multiply(restWorld))) > 1 - 1e-9);
  });

  test('head pose on an unskinned avatar: a `Head` node under a rotated parent turns about its origin', () => {
    const parent = new THREE.Group();
    parent.quaternion.setFromEuler(new THREE.Euler(0.2, -1.1, 0.4));
    parent.position.set(0, 1.5, 0);
    const headNode = new THREE.Group();
    headNode.name = 'Head';
    headNode.position.set(0, 0.05, 0);
    headNode.quaternion.setFromEuler(new THREE.Euler(-0.3, 0.6, 0));
    const geo = new THREE.BoxGeometry(0.15, 0.2, 0.18).translate(0, 0.1, 0);
    geo.morphAttributes.position = [new THREE.Float32BufferAttribute(new Float32Array(geo.attributes.position.count * 3).fill(0.001), 3)];
    geo.morphTargetsRelative = true;
    const face = new THREE.Mesh(geo, new THREE.MeshBasicMaterial());
    face.name = 'Face';
    face.updateMorphTargets();
    face.morphTargetDictionary = { EyeBlinkLeft: 0 };
    const body = new THREE.Mesh(new THREE.BoxGeometry(0.4, 0.6, 0.2), new THREE.MeshBasicMaterial());
    body.name = 'Body';
    headNode.add(face);
    parent.add(headNode, body);
    const root = new THREE.Group().add(parent);
    const rig = new AvatarRig(root);
    assert.equal(rig.headNode, headNode);
    assert.deepEqual(rig.supported, ['eyeBlinkLeft']);
    rig.object3d.updateMatrixWorld(true);
    const restWorld = headNode.getWorldQuaternion(new THREE.Quaternion()), restPos = headNode.getWorldPosition(new THREE.Vector3());
    const q = new THREE.Quaternion().setFromEuler(new THREE.Euler(0.1, 0.35, -0.2, 'YXZ'));
    rig.apply(null, { quaternion: q.toArray(), ok: true });
    rig.object3d.updateMatrixWorld(true);
    assert.ok(Math.abs(headNode.getWorldQuaternion(new THREE.Quaternion()).dot(q.clone().multiply(restWorld))) > 1 - 1e-6);
    assert.ok(headNode.getWorldPosition(new THREE.Vector3()).distanceTo(restPos) < 1e-6);
    assert.ok(rig.headBox.containsPoint(new THREE.Vector3().setFromMatrixPosition(face.matrixWorld)));
    assert.ok(!rig.headBox.containsPoint(new THREE.Vector3(0, 1.2, 0)), 'the body is not part of the head box');
    rig.reset();
    rig.object3d.updateMatrixWorld(true);
    assert.ok(Math.abs(headNode.getWorldQuaternion(new THREE.Quaternion()).dot(restWorld)) > 1 - 1e-9);
  });

  test('apply() binds every target of a many-target avatar and drives each one (its cost is measured by npm run bench)', async () => {
    const names = AU_NAMES.flatMap(arkitShapesOf);
    const bytes = tinyGltf({ targets: names.map((name) => ({ name })) });
    const rig = await loadAvatar(bytes);
    assert.equal(rig.missing.length, 0);
    const aus = Float32Array.from({ length: 24 }, (_, k) => (k + 1) / 25);
    rig.apply(aus, null);
    for (const b of rig.bindings) assert.ok(Math.abs(b.mesh.morphTargetInfluences[b.target] - aus[AU_NAMES.indexOf(b.au)]) < 1e-6, b.name);
    rig.apply(null, null);
    for (const b of rig.bindings) assert.equal(b.mesh.morphTargetInfluences[b.target], 0, b.name);
  });
});

// ---------------------------------------------------------------------------------------------
// Rendering in Chromium.

// Where each AU is expected to change the image: a vertical band relative to the nose tip, in units
// of the face's screen width (negative = above the nose), and for sided AUs the avatar's own side.
const BANDS = {
  eye: [-0.55, -0.02], brow: [-0.8, -0.1], nose: [-0.45, 0.35], cheek: [-0.45, 0.9], mouth: [-0.1, 1.2],
};
const bandOf = (id) => (id.startsWith('eye') ? 'eye' : id.startsWith('brow') ? 'brow' : id === 'noseSneer' ? 'nose' : id === 'cheekPuff' ? 'cheek' : 'mouth');
const sideOf = (id) => (id.endsWith('Left') ? 'left' : id.endsWith('Right') ? 'right' : null);

// jawLeft/jawRight move the whole jaw sideways (both sides of the face change): their side is checked
// by the direction the lower face moves, not by where the change is.
const SHIFTS = new Set(['jawLeft', 'jawRight']);
// AUs a third-party avatar shows only faintly at this size (measured, reported, not hidden): they must
// still change the image in their region and on their side, but need not pass the visibility bar.
const KNOWN_WEAK = {
  // 7 mm of forehead motion on an untextured, evenly lit forehead with no eyebrows: max ~11 gray levels.
  'makehuman-head': ['browOuterUpLeft', 'browOuterUpRight'],
};

/** The expected region (px) of an AU. Puppet mode: the avatar's own left is on the viewer's right. */
function regionOf(id, info, mirror = false) {
  const [noseX, noseY] = info.nose, u = info.face.x1 - info.face.x0;
  const [b0, b1] = BANDS[bandOf(id)];
  const r = { x0: Math.max(0, info.head.x0), x1: Math.min(info.size, info.head.x1), y0: Math.max(0, noseY + b0 * u), y1: Math.min(info.size, noseY + b1 * u) };
  const side = SHIFTS.has(id) ? null : sideOf(id);
  if (side) {
    const viewerRight = (side === 'left') !== mirror;
    if (viewerRight) r.x0 = noseX - 0.04 * u; else r.x1 = noseX + 0.04 * u;
  }
  return r;
}

/** |a - b| per pixel (mean of RGB): total, inside `r`, its share, centroid, share right of `xSplit`. */
function diffStats(a, b, size, r, xSplit) {
  let total = 0, inside = 0, sx = 0, sy = 0, right = 0, max = 0;
  for (let y = 0; y < size; y++) {
    for (let x = 0; x < size; x++) {
      const i = (y * size + x) * 4;
      const d = (Math.abs(a[i] - b[i]) + Math.abs(a[i + 1] - b[i + 1]) + Math.abs(a[i + 2] - b[i + 2])) / 3;
      if (d === 0) continue;
      total += d; sx += d * x; sy += d * y;
      if (d > max) max = d;
      if (x > xSplit) right += d;
      if (r && x >= r.x0 && x < r.x1 && y >= r.y0 && y < r.y1) inside += d;
    }
  }
  const area = r ? Math.max(1, (r.x1 - r.x0) * (r.y1 - r.y0)) : 1;
  return { mean: total / (size * size), meanIn: inside / area, share: total ? inside / total : 0, cx: sx / total, cy: sy / total, right: total ? right / total : 0, max };
}

/**
 * The horizontal shift dx (px) for which a(x, y) best matches b(x - dx, y) (luminance SAD), over the
 * pixels of r that differ between a and b (static pixels would favour dx = 0).
 */
function horizontalShift(a, b, size, r, maxShift = 12) {
  const lum = (img, i) => img[i] * 0.3 + img[i + 1] * 0.59 + img[i + 2] * 0.11;
  const x0 = Math.max(maxShift, Math.round(r.x0)), x1 = Math.min(size - maxShift, Math.round(r.x1));
  const y0 = Math.max(0, Math.round(r.y0)), y1 = Math.min(size, Math.round(r.y1));
  const changed = [];
  for (let y = y0; y < y1; y++) for (let x = x0; x < x1; x++) if (Math.abs(lum(a, (y * size + x) * 4) - lum(b, (y * size + x) * 4)) > 4) changed.push(y * size + x);
  let best = 0, bestErr = Infinity;
  for (let dx = -maxShift; dx <= maxShift; dx++) {
    let err = 0;
    for (const p of changed) err += Math.abs(lum(a, p * 4) - lum(b, (p - dx) * 4));
    if (err < bestErr - 1e-9) { bestErr = err; best = dx; }
  }
  return best;
}

// ---------------------------------------------------------------------------------------------
// Where the default avatar's targets move its skin: the page's morphed vertices (metres, root frame).

// Regions of the default avatar's face at rest, measured on its MakeHuman mesh: boxes relative to
// the nose tip in face widths (u = faceBox width, 138 mm); +x its own left, +y up, +z toward the
// viewer. Paired regions are boxes in |x|, measured on each side apart.
const FACE_REGIONS = {
  cheek: { paired: true, x: [0.30, 0.45], y: [-0.25, 0], z: [-0.5, 0] },           // beside the mouth, below the cheekbone
  mouthCorner: { paired: true, x: [0.16, 0.24], y: [-0.24, -0.16], z: [-0.3, 0] },
  noseWing: { paired: true, x: [0.11, 0.25], y: [-0.1, 0.15], z: [-0.3, 0] },     // the alae and the nose's side walls
  glabella: { x: [-0.07, 0.07], y: [0.35, 0.5], z: [-0.3, 0] },                    // between the brows
  chin: { x: [-0.12, 0.12], y: [-0.62, -0.42], z: [-0.35, 0] },
};

// What each AU must do to those regions at weight 1 (mm): d.<region>.<left|right|mid> = the mean
// displacement {x, y, z} there. `size` is the one number that must scale with the weight.
const len = (v) => Math.hypot(v.x, v.y, v.z);
const outward = (d) => Math.min(d.left.x, -d.right.x);
const TARGET_SHAPES = {
  cheekPuff: {
    size: (d) => Math.min(d.cheek.left.z, d.cheek.right.z),
    expect: (d) => ({
      'both cheeks bulge forward (+z) by 2 mm or more': d.cheek.left.z > 2 && d.cheek.right.z > 2,
      'and outward (+|x|)': outward(d.cheek) > 0.3,
      'the mouth corners move less than the cheeks': len(d.mouthCorner.left) < 0.7 * len(d.cheek.left) && len(d.mouthCorner.right) < 0.7 * len(d.cheek.right),
    }),
  },
  noseSneer: {
    size: (d) => Math.min(d.noseWing.left.y, d.noseWing.right.y),
    expect: (d) => ({
      'both nose wings rise (+y) by 1 mm or more': d.noseWing.left.y > 1 && d.noseWing.right.y > 1,
      'the nose shortens (wings up, glabella down): it wrinkles': d.glabella.mid.y < 0 && d.noseWing.left.y - d.glabella.mid.y > 2,
    }),
  },
  jawForward: {
    size: (d) => d.chin.mid.z,
    expect: (d) => ({
      'the chin moves forward (+z) by 3 mm or more': d.chin.mid.z > 3,
      'and not sideways': Math.abs(d.chin.mid.x) < 0.1 * d.chin.mid.z,
    }),
  },
  jawLeft: {
    size: (d) => d.chin.mid.x,
    expect: (d) => ({
      'the chin moves to the avatar\'s own left (+x) by 3 mm or more': d.chin.mid.x > 3,
      'more sideways than forward': d.chin.mid.x > Math.abs(d.chin.mid.z),
    }),
  },
  jawRight: {
    size: (d) => -d.chin.mid.x,
    expect: (d) => ({
      'the chin moves to the avatar\'s own right (-x) by 3 mm or more': d.chin.mid.x < -3,
      'more sideways than forward': -d.chin.mid.x > Math.abs(d.chin.mid.z),
    }),
  },
  mouthFrown: {
    size: (d) => -Math.max(d.mouthCorner.left.y, d.mouthCorner.right.y),
    expect: (d) => ({
      'both mouth corners go down (-y) by 2 mm or more': d.mouthCorner.left.y < -2 && d.mouthCorner.right.y < -2,
      'the chin stays': len(d.chin.mid) < 0.3 * -d.mouthCorner.left.y,
    }),
  },
};

/** The page's morphed vertices of the skin primitive (Float32Array xyz). */
async function skinVertices(page, aus) {
  const meshes = await page.evaluate((a) => window.avatar.vertices({ aus: a }), aus);
  const b = Buffer.from(meshes.find((m) => m.material === 'skin').positions, 'base64');
  return new Float32Array(b.buffer, b.byteOffset, b.length / 4);
}

/** FACE_REGIONS as vertex indices of the rest skin: { left, right } or { mid } per region. */
function faceRegions(rest, u) {
  let tip = 0;
  for (let i = 2; i < rest.length; i += 3) if (rest[i] > rest[tip * 3 + 2]) tip = (i - 2) / 3;
  const [nx, ny, nz] = rest.subarray(tip * 3, tip * 3 + 3);
  const inside = (v, [a, b]) => v >= a && v <= b;
  const out = {};
  for (const [name, r] of Object.entries(FACE_REGIONS)) {
    const sides = r.paired ? { left: [], right: [] } : { mid: [] };
    for (let i = 0; i < rest.length / 3; i++) {
      const x = (rest[i * 3] - nx) / u, y = (rest[i * 3 + 1] - ny) / u, z = (rest[i * 3 + 2] - nz) / u;
      if (!inside(r.paired ? Math.abs(x) : x, r.x) || !inside(y, r.y) || !inside(z, r.z)) continue;
      (r.paired ? sides[x > 0 ? 'left' : 'right'] : sides.mid).push(i);
    }
    out[name] = sides;
  }
  return out;
}

/** The mean displacement (mm) of each region between the rest and the moved skin. */
function regionShifts(regions, rest, moved) {
  const mean = (idx) => {
    const s = [0, 0, 0];
    for (const i of idx) for (let c = 0; c < 3; c++) s[c] += moved[i * 3 + c] - rest[i * 3 + c];
    const [x, y, z] = s.map((v) => (v / Math.max(1, idx.length)) * 1000);
    return { x, y, z };
  };
  return Object.fromEntries(Object.entries(regions).map(([name, sides]) => [name, Object.fromEntries(Object.entries(sides).map(([k, idx]) => [k, mean(idx)]))]));
}

const STRENGTHS = [0.5, 1];
const SIDE_VIEW = 90; // degrees the camera orbits toward the avatar's own left: its left profile

/** Checks each TARGET_SHAPES AU on the skin at every strength: problems and one report row per AU. */
async function targetShapeProblems(page, info) {
  const u = info.faceBox[1][0] - info.faceBox[0][0];
  const rest = await skinVertices(page, null);
  const regions = faceRegions(rest, u);
  const problems = [], rows = [];
  for (const [name, sides] of Object.entries(regions)) {
    for (const [side, idx] of Object.entries(sides)) if (idx.length < 10) problems.push(`face region ${name} (${side}) has ${idx.length} vertices: has the mesh changed?`);
  }
  for (const [id, shape] of Object.entries(TARGET_SHAPES)) {
    const at = {};
    for (const w of STRENGTHS) at[w] = regionShifts(regions, rest, await skinVertices(page, onehot(id, w)));
    for (const [what, ok] of Object.entries(shape.expect(at[1]))) if (!ok) problems.push(`${id} at 1.0: ${what}`);
    const ratio = shape.size(at[0.5]) / shape.size(at[1]);
    if (!(ratio >= 0.4 && ratio <= 0.6)) problems.push(`${id}: at 0.5 it moves ${fmt(ratio)} of its displacement at 1.0 (linear: 0.5)`);
    const moved = Object.entries(at[1]).flatMap(([name, sides]) => Object.entries(sides).filter(([, v]) => len(v) > 0.3)
      .map(([side, v]) => `${name}${side === 'mid' ? '' : ` ${side}`} (${fmt(v.x, 1)}, ${fmt(v.y, 1)}, ${fmt(v.z, 1)})`));
    rows.push(`#   ${id.padEnd(11)} ${fmt(shape.size(at[0.5]))} / ${fmt(shape.size(at[1]))} mm at 0.5 / 1.0 (ratio ${fmt(ratio)}); at 1.0 (x, y, z) mm: ${moved.join(', ')}`);
  }
  return { problems, rows };
}

/** The render of an AU at each strength changes its region of the face (front view), the jaw to its side. */
function strengthRenderProblems(id, imgs, neutral, info) {
  const problems = [], stats = STRENGTHS.map((w) => diffStats(imgs[w], neutral, info.size, regionOf(id, info), info.nose[0]));
  stats.forEach((s, k) => {
    const at = `${id} at ${STRENGTHS[k]}`;
    if (!(s.share > 0.6)) problems.push(`${at}: only ${fmt(s.share * 100, 0)}% of the change is in its region`);
    if (!SHIFTS.has(id) && !(s.right > 0.3 && s.right < 0.7)) problems.push(`${at}: ${fmt(s.right * 100, 0)}% of the change on the viewer's right (both sides expected)`);
  });
  const [half, full] = stats;
  if (!(half.meanIn > 0.25 && half.meanIn < full.meanIn)) problems.push(`${id}: change in its region ${fmt(half.meanIn)} at 0.5, ${fmt(full.meanIn)} at 1.0 (expected visible, and less than at 1.0)`);
  let row = `#   ${id.padEnd(11)} in-region ${fmt(half.meanIn)} / ${fmt(full.meanIn)}, share ${fmt(half.share)} / ${fmt(full.share)}, right ${fmt(half.right)} / ${fmt(full.right)}`;
  if (SHIFTS.has(id)) {
    const [dxHalf, dxFull] = STRENGTHS.map((w) => horizontalShift(imgs[w], neutral, info.size, jawRegion(id, info)));
    const sign = sideOf(id) === 'left' ? 1 : -1; // puppet mode: the avatar's own left is the viewer's right
    if (!(sign * dxHalf > 0 && sign * dxFull >= sign * dxHalf)) problems.push(`${id}: the lower face moves ${dxHalf} px at 0.5, ${dxFull} px at 1.0 (expected ${sign > 0 ? 'right' : 'left'} on screen, more at 1.0)`);
    row += `, lower face shifts ${dxHalf} / ${dxFull} px`;
  }
  return { problems, row };
}

/** Where the jaw's sideways shift is measured: the AU's region below the nostrils. */
const jawRegion = (id, info) => ({ ...regionOf(id, info), y0: info.nose[1] + 0.15 * (info.face.x1 - info.face.x0) });
const savePng = (file, dataUrl) => writeFileSync(join(OUT, file), Buffer.from(dataUrl.split(',')[1], 'base64'));

const decode = (b64) => new Uint8Array(Buffer.from(b64, 'base64'));
const onehot = (id, v = 1) => AU_NAMES.map((n) => (n === id ? v : 0));
const fmt = (v, d = 2) => (Number.isFinite(v) ? v.toFixed(d) : String(v));

describe('avatar rig rendered in headless Chromium', { skip: SKIP_CHROMIUM }, () => {
  let server, browser, page;
  before(async () => {
    const sep = tinyGltf({ targets: [{ name: 'jawOpen' }, { name: 'eyeBlink_L' }], external: 'tiny.bin' });
    const routes = { '/_test/models/tiny.gltf': sep.json, '/_test/models/tiny.bin': sep.bin };
    for (const a of AVATARS) if (a.url.startsWith('/_shared/') && !a.skip) routes[a.url] = readFileSync(a.path);
    server = await serveRepo(routes);
    browser = await launchChromium();
    page = await browser.newPage();
    page.on('pageerror', (e) => console.log(`# page error: ${e.message}`));
    await page.goto(server.url('/tests/browser/avatar-render.html'));
    await page.waitForFunction(() => window.avatarReady === true, null, { timeout: 60_000 });
    mkdirSync(OUT, { recursive: true });
  });
  after(async () => {
    await browser?.close();
    server?.close();
  });

  test('the page uses the helpers\' import map', async () => {
    const map = JSON.parse(readFileSync(join(ROOT, 'tests', 'browser', 'avatar-render.html'), 'utf8').match(/<script type="importmap">([\s\S]*?)<\/script>/)[1]);
    for (const [k, v] of Object.entries(map.imports)) assert.equal(v, IMPORT_MAP.imports[k], k);
  });

  test('load errors in the page: NOT_GLTF, TOO_LARGE (URL and File), NO_MORPH_TARGETS, FETCH', async () => {
    const b64 = (buf) => Buffer.from(buf).toString('base64');
    let r = await page.evaluate((s) => window.avatar.tryLoad(s, { base64: true }), b64(Buffer.from('<html>not a model</html>')));
    assert.equal(r.code, 'NOT_GLTF', r.message);
    r = await page.evaluate((s) => window.avatar.tryLoad(s, { base64: true, blob: true }), b64(tinyGltf()));
    assert.equal(r.code, 'NO_MORPH_TARGETS', r.message);
    r = await page.evaluate((s) => window.avatar.tryLoad(s, { base64: true, blob: true, maxBytes: 64 }), b64(tinyGltf()));
    assert.equal(r.code, 'TOO_LARGE', r.message);
    r = await page.evaluate(() => window.avatar.tryLoad('/tests/browser/avatar-render.html', { maxBytes: 1000 }));
    assert.equal(r.code, 'TOO_LARGE', r.message);
    r = await page.evaluate(() => window.avatar.tryLoad('/tests/browser/avatar-render.html'));
    assert.equal(r.code, 'NOT_GLTF', r.message);
    r = await page.evaluate(() => window.avatar.tryLoad('/no/such/avatar.glb'));
    assert.equal(r.code, 'FETCH', r.message);
    assert.match(r.message, /avatar\.glb.*404/);
  });

  test('a .gltf by URL loads its external buffer from beside it; dispose() frees the GPU resources', async () => {
    const r = await page.evaluate(() => window.avatar.tryLoad('/_test/models/tiny.gltf'));
    assert.ok(r.ok, r.message);
    assert.deepEqual(r.supported, ['eyeBlinkLeft', 'jawOpen']);
    for (const a of AVATARS.filter((x) => !x.skip && existsSync(x.path)).slice(0, 1)) {
      const cycles = [];
      for (let i = 0; i < 3; i++) {
        const info = await page.evaluate((u) => window.avatar.load(u), a.url);
        assert.ok(info.ok, info.message);
        await page.evaluate(() => window.avatar.render({ aus: new Array(24).fill(0.5), pixels: false }));
        cycles.push(await page.evaluate(() => window.avatar.disposeCheck()));
      }
      console.log(`# dispose ${a.name}: renderer.info.memory ${cycles.map((m) => `${JSON.stringify(m.before)} -> ${JSON.stringify(m.after)}`).join(', ')}`);
      for (const m of cycles) {
        assert.ok(m.before.geometries > 0);
        assert.equal(m.after.geometries, 0);
        assert.ok(m.after.textures < m.before.textures);
        assert.equal(m.inScene, 0);
      }
      // nothing accumulates from one avatar to the next (the renderer keeps one texture of its own)
      assert.deepEqual(cycles[2].after, cycles[0].after);
      assert.deepEqual(cycles[2].before, cycles[0].before);
    }
  });

  for (const avatar of AVATARS) {
    test(`${avatar.name}: AUs change their region on the right side, mirror swaps sides, head pose turns the documented way`, { skip: avatar.skip, timeout: 600_000 }, async () => {
      if (avatar.required) assert.ok(existsSync(avatar.path), `the default avatar ${avatar.path} is missing`);
      const info = await page.evaluate((u) => window.avatar.load(u), avatar.url);
      assert.ok(info.ok, `${avatar.name}: ${info.code}: ${info.message}`);
      assert.deepEqual([...info.supported, ...info.missing].sort(), [...AU_NAMES].sort());
      console.log(`# ${avatar.name}: head node "${info.headNode}" (${info.headNodeType}${info.skinned ? ', skinned' : ''}), pivot ${info.pivot.map((v) => fmt(v, 3))}, `
        + `${info.meshes.length} meshes bound, ${info.bindings.length} targets, missing: ${info.missing.join(', ') || 'none'}`);
      if (avatar.required) assert.deepEqual(info.missing, [], 'the default avatar shows all 24 AUs');
      const u = info.face.x1 - info.face.x0;
      assert.ok(u > 60 && info.nose[0] > 0.3 * info.size && info.nose[0] < 0.7 * info.size, `the face is framed (width ${u}px, nose ${info.nose})`);

      const render = async (opts, keep) => decode((await page.evaluate((o) => window.avatar.render(o), { ...opts, keep })).rgba);
      const neutral = await render({}, 'neutral');
      const rects = {}, stats = {}, imgs = {}, shifts = {};
      const rows = [];
      for (const id of AU_NAMES) {
        const img = await render({ aus: onehot(id) }, id);
        imgs[id] = img;
        const r = regionOf(id, info);
        rects[id] = r;
        const s = diffStats(img, neutral, info.size, r, info.nose[0]);
        stats[id] = s;
        rows.push(`#   ${id.padEnd(17)} mean ${fmt(s.mean)}  in-region ${fmt(s.meanIn)}  share ${fmt(s.share)}  right ${fmt(s.right)}  centroid (${fmt(s.cx - info.nose[0], 0)}, ${fmt(s.cy - info.nose[1], 0)}) px from the nose  max ${fmt(s.max, 0)}`);
      }
      console.log(`# ${avatar.name}: |AU(1.0) - neutral| (gray levels; face width ${fmt(u, 0)} px)\n${rows.join('\n')}`);
      const sheet = async (mode, file) => {
        const url = await page.evaluate((o) => window.avatar.sheet(o), { mode, rects, title: `${avatar.name}: ${mode === 'diff' ? '|AU = 1 - neutral| x4, expected region in red' : 'neutral and each AU at 1.0'} (puppet mode)` });
        savePng(file, url);
      };
      await sheet('render', `avatar-contact-${avatar.name}.png`);
      await sheet('diff', `avatar-diff-${avatar.name}.png`);

      const problems = [], weak = [];
      const knownWeak = KNOWN_WEAK[avatar.name] ?? [];
      for (const id of AU_NAMES) {
        const s = stats[id];
        if (info.missing.includes(id)) {
          if (s.mean > 0) problems.push(`${id} is reported missing but changes the image`);
          continue;
        }
        if (!(s.meanIn > 0.5)) {
          if (knownWeak.includes(id) && s.meanIn > 0.05) weak.push(`${id} (${fmt(s.meanIn)} gray levels in its region, max ${fmt(s.max, 0)})`);
          else problems.push(`${id}: too little change in its region (${fmt(s.meanIn)} gray levels)`);
        } else if (knownWeak.includes(id)) {
          problems.push(`${id} is listed in KNOWN_WEAK for ${avatar.name} but now changes clearly (${fmt(s.meanIn)}): update the list`);
        }
        if (!(s.share > 0.6)) problems.push(`${id}: only ${fmt(s.share * 100, 0)}% of the change is in its region`);
        const side = sideOf(id);
        if (SHIFTS.has(id)) {
          const dx = horizontalShift(imgs[id], neutral, info.size, jawRegion(id, info));
          shifts[id] = dx;
          if (side === 'left' && !(dx > 0)) problems.push(`${id}: the lower face moves ${dx} px (expected toward the viewer's right, the avatar's own left)`);
          if (side === 'right' && !(dx < 0)) problems.push(`${id}: the lower face moves ${dx} px (expected toward the viewer's left)`);
        } else if (side === 'left' && !(s.right > 0.7)) {
          problems.push(`${id}: ${fmt(s.right * 100, 0)}% of the change on the viewer's right (the avatar's own left)`);
        } else if (side === 'right' && !(s.right < 0.3)) {
          problems.push(`${id}: ${fmt(s.right * 100, 0)}% of the change on the viewer's right (expected on the viewer's left)`);
        }
        const band = bandOf(id);
        if ((band === 'eye' || band === 'brow') && !(s.cy < info.nose[1])) problems.push(`${id}: changes below the nose`);
        if (band === 'mouth' && !(s.cy > info.nose[1])) problems.push(`${id}: changes above the nose tip`);
      }
      // brows above the eyes, the eyes above the mouth
      for (const side of ['Left', 'Right']) {
        for (const brow of [`browDown${side}`, `browOuterUp${side}`]) {
          if (stats[brow].mean && stats[`eyeBlink${side}`].mean && !(stats[brow].cy < stats[`eyeBlink${side}`].cy)) problems.push(`${brow} changes below eyeBlink${side}`);
        }
      }
      console.log(`# ${avatar.name}: jaw sideways shift ${Object.entries(shifts).map(([k, v]) => `${k} ${v} px`).join(', ')}; `
        + `faint AUs (known, reported): ${weak.join(', ') || 'none'}`);
      assert.deepEqual(problems, [], `${avatar.name}:\n${problems.join('\n')}`);

      // Mirror mode: the same AU moves the other side.
      for (const id of ['eyeBlinkLeft', 'eyeBlinkRight', 'mouthSmileLeft', 'mouthSmileRight', 'browOuterUpLeft', 'jawLeft']) {
        if (info.missing.includes(id)) continue;
        const img = await render({ aus: onehot(id), mirror: true });
        if (SHIFTS.has(id)) {
          const dx = horizontalShift(img, neutral, info.size, jawRegion(id, info));
          assert.ok(Math.sign(dx) === -Math.sign(shifts[id]) && dx !== 0, `${id} in mirror mode moves the jaw ${dx} px (puppet: ${shifts[id]} px)`);
          continue;
        }
        const s = diffStats(img, neutral, info.size, regionOf(id, info, true), info.nose[0]);
        const onViewerRight = sideOf(id) === 'right'; // mirrored
        assert.ok(onViewerRight ? s.right > 0.7 : s.right < 0.3, `${id} in mirror mode: ${fmt(s.right * 100, 0)}% on the viewer's right`);
        assert.ok(s.share > 0.6, `${id} in mirror mode: ${fmt(s.share * 100, 0)}% in its region`);
      }
      // Mirror mode with no AUs is the neutral face.
      assert.equal(diffStats(await render({ mirror: true }), neutral, info.size, null, 0).mean, 0);

      // Head pose. The camera looks along -z at the avatar, which faces +z (+x = the viewer's right,
      // and also the avatar's own left). yaw > 0 (the subject turns to their own left) rotates about
      // +y by +yaw: the nose (+z) swings toward +x, the viewer's right, and the avatar turns to its
      // own left. pitch > 0 (looks up) rotates about +x by -pitch: the nose swings toward +y, up the
      // screen. roll > 0 rotates about +z (toward the viewer) by +roll: counter-clockwise on screen,
      // so the top of the head moves to the viewer's left. Mirror mode negates yaw and roll.
      await page.evaluate(() => window.avatar.clearSheet());
      const poseAt = async (yawPitchRoll, mirror = false) => {
        const keep = `${mirror ? 'mirror ' : ''}yaw ${yawPitchRoll[0]} pitch ${yawPitchRoll[1]} roll ${yawPitchRoll[2]}`;
        const out = await page.evaluate((o) => window.avatar.render(o), { pose: { yawPitchRoll }, mirror, keep });
        return { ...out, img: decode(out.rgba) };
      };
      const rest = await poseAt([0, 0, 0]);
      assert.equal(diffStats(rest.img, neutral, info.size, null, 0).mean, 0, 'a zero pose is the rest pose');
      const dx = (p) => p.nose[0] - rest.nose[0], dy = (p) => p.nose[1] - rest.nose[1];
      const yawL = await poseAt([20, 0, 0]);
      const yawM = await poseAt([20, 0, 0], true);
      const pitch = await poseAt([0, 15, 0]);
      const roll = await poseAt([0, 0, 20]);
      const rollM = await poseAt([0, 0, 20], true);
      const poseSheet = await page.evaluate((title) => window.avatar.sheet({ columns: 6, title }), `${avatar.name}: head pose (degrees; yaw > 0 = turns to its own left)`);
      savePng(`avatar-pose-${avatar.name}.png`, poseSheet);
      const angle = (p) => Math.atan2(-(p.top[1] - p.nose[1]), p.top[0] - p.nose[0]) * 180 / Math.PI; // CCW, screen y down
      console.log(`# ${avatar.name} pose: yaw+20 nose dx ${fmt(dx(yawL), 1)} px (mirror ${fmt(dx(yawM), 1)}); pitch+15 nose dy ${fmt(dy(pitch), 1)} px; `
        + `roll+20 nose->top turns ${fmt(angle(roll) - angle(rest), 1)}° (mirror ${fmt(angle(rollM) - angle(rest), 1)}°)`);
      assert.ok(dx(yawL) > 0.05 * u, 'yaw > 0: the nose moves to the viewer\'s right');
      assert.ok(Math.abs(dy(yawL)) < 0.3 * dx(yawL), 'yaw does not move the nose up or down much');
      assert.ok(dx(yawM) < -0.05 * u && Math.abs(dx(yawM) + dx(yawL)) < 0.1 * dx(yawL), 'mirror: the same yaw turns the other way, as far');
      assert.ok(dy(pitch) < -0.03 * u, 'pitch > 0: the nose moves up the screen');
      // (the nose tip and the crown lie at different depths and the pivot is off the camera axis, so
      // perspective makes the on-screen angle a little smaller than the roll)
      assert.ok(Math.abs(angle(roll) - angle(rest) - 20) < 5, 'roll +20: counter-clockwise as the viewer sees it');
      assert.ok(Math.abs(angle(rollM) - angle(rest) + 20) < 5, 'mirror: roll clockwise');
      for (const p of [yawL, pitch, roll]) assert.ok(diffStats(p.img, rest.img, info.size, null, 0).mean > 1, 'the pose changes the render');
      // An unreliable pose holds the rest pose.
      const held = decode((await page.evaluate(() => window.avatar.render({ pose: { yawPitchRoll: [30, 10, 5], ok: false } }))).rgba);
      assert.equal(diffStats(held, neutral, info.size, null, 0).mean, 0, 'ok === false: rest pose');
    });
  }

  // Issue 12: the AUs the model now learns from exact labels must read right on the default avatar at
  // half and full strength: the skin moves where and the way each is named, linearly (vertices), and
  // the render changes in the AU's region (pixels). Contact sheet: avatar-au-strength-aumotion-head.png.
  test('aumotion-head: cheekPuff, noseSneer, jawForward, jawLeft/Right and mouthFrown move the right way at 0.5 and 1.0', async () => {
    const avatar = AVATARS[0];
    const info = await page.evaluate((u) => window.avatar.load(u), avatar.url);
    assert.ok(info.ok, `${avatar.name}: ${info.code}: ${info.message}`);
    const shapes = await targetShapeProblems(page, info);
    console.log(`# ${avatar.name}: skin displacement per AU (mean over a face region; +x its own left)\n${shapes.rows.join('\n')}`);

    const render = async (opts, keep) => decode((await page.evaluate((o) => window.avatar.render(o), { ...opts, keep })).rgba);
    const ids = Object.keys(TARGET_SHAPES), front = {};
    for (const view of [0, SIDE_VIEW]) {
      for (const w of STRENGTHS) {
        const neutral = await render({ view }, `${view ? 'side' : 'front'} neutral`);
        if (view === 0) front.neutral = neutral;
        for (const id of ids) {
          const img = await render({ aus: onehot(id, w), view }, `${view ? 'side' : 'front'} ${id} ${w}`);
          if (view === 0) (front[id] ??= {})[w] = img;
        }
      }
    }
    savePng(`avatar-au-strength-${avatar.name}.png`, await page.evaluate((o) => window.avatar.sheet(o), { columns: ids.length + 1, title: `${avatar.name}: rows front 0.5, front 1.0, left profile 0.5, left profile 1.0` }));
    const renders = ids.map((id) => strengthRenderProblems(id, front[id], front.neutral, info));
    console.log(`# ${avatar.name}: |AU - neutral| at 0.5 / 1.0, front view (gray levels)\n${renders.map((r) => r.row).join('\n')}`);
    const problems = [...shapes.problems, ...renders.flatMap((r) => r.problems)];
    assert.deepEqual(problems, [], `${avatar.name}:\n${problems.join('\n')}`);
  });
});
