// VRM avatars (VRM 0.x and 1.0) through @pixiv/three-vrm: web/src/vrmRig.js, the AU -> preset
// mapping web/src/vrmExpressionMap.js, VRM sniffing in web/src/avatarBinding.js.
//
// Models: the test VRMs that models/avatar/build_test_vrm.js makes from the default avatar (VRM 1.0
// and 0.x, built in memory: never skipped), and from ../shared/data/avatars/vrm (skipped with a
// message when absent): Godette VRM 0.x and its VRM 1.0 conversion (preset expressions on
// morph targets, spring bones, MToon), 01_Crimsom_Avatar (no expressions at all) and the two vrm-c
// isBinary/override conformance samples.
//
// Node: sniffing by glTF extensions (not names), the mapping's formulas, what each model binds, the
// expression weights and morph influences from AUs (mirror swaps sides), isBinary/override through
// three-vrm, the head pose on the humanoid neck and head (both VRM versions), the no-expression
// path, and exportAnimationGlb's UNSUPPORTED for a VRM.
// Headless Chromium: each model loads through <aumotion-avatar> (setAvatar with a File, or the `src`
// attribute), and from AU input the render changes where it must: blink in the eyes, jawOpen and
// mouthSmile in the mouth, eyeBlinkLeft on the avatar's own left (the viewer's right; the other
// side in mirror mode), and a yaw moves the face's pixels to the viewer's right (left in mirror
// mode). The default avatar never loads three-vrm. Contact sheets: tests/output/vrm-<model>.png.
// End to end (needs ../shared and ffmpeg): the built page, a fake camera playing a real clip, a VRM
// picked in #avatar-file: the camera drives its blink, mouth and smile expressions and the render.
import { test, describe, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import * as THREE from 'three';
import { PNG } from 'pngjs';
import { ROOT, SHARED, SKIP_FFMPEG } from './helpers/fixtures.js';
import { IMPORT_MAP, SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';
import { buildTestVrm } from '../models/avatar/build_test_vrm.js';
import { loadAvatar, AvatarRig } from '../web/src/avatarRig.js';
import { sniffGltf } from '../web/src/avatarBinding.js';
import { exportAnimationGlb } from '../web/src/animationExporter.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { AU_NAMES } from '../web/src/auNames.js';
import { VRM_PRESETS, planVrmPresets, vrmPresetWeights } from '../web/src/vrmExpressionMap.js';

const OUT = join(ROOT, 'tests', 'output');
const VRM_DIR = join(SHARED, 'avatars', 'vrm');
const shared = (file) => ({ path: join(VRM_DIR, file), skip: existsSync(join(VRM_DIR, file)) ? false : `needs ${join(VRM_DIR, file)} (../shared is absent in a fresh clone)` });
const GODETTE_1 = shared('Godette_vrm1_converted.vrm');
const GODETTE_0 = shared('Godette_vrm_v4.vrm');
const CRIMSOM = shared('01_Crimsom_Avatar.vrm');
const OVERRIDES = shared('VRMC_vrm_expressions_isBinary_Overrides.vrm');
const OVERRIDDEN = shared('VRMC_vrm_expressions_isBinary_Overridden.vrm');
const TEST_VRM_1 = buildTestVrm({ version: '1' });
const TEST_VRM_0 = buildTestVrm({ version: '0' });

const at = (id) => AU_NAMES.indexOf(id);
const aus = (values = {}) => { const a = new Float32Array(24); for (const [id, v] of Object.entries(values)) a[at(id)] = v; return a; };
const expr = (rig, name) => rig.vrm.expressionManager.getExpression(name);
const rootQuaternion = (rig, node) => {
  rig.object3d.updateMatrixWorld(true);
  const q = node.getWorldQuaternion(new THREE.Quaternion());
  return rig.object3d.getWorldQuaternion(new THREE.Quaternion()).invert().multiply(q);
};
const quiet = async (fn) => { // three-vrm warns about VRM 0.x look-at curves; GLTFLoader about blank textures
  const warn = console.warn;
  console.warn = () => {};
  try { return await fn(); } finally { console.warn = warn; }
};
const load = (src, options) => quiet(() => loadAvatar(src, options));

describe('VRM in Node', () => {
  test('sniffing: the glTF extensions say VRM, whatever the name; plain glTF named .vrm is glTF', async () => {
    assert.equal(sniffGltf(TEST_VRM_1).vrm, '1');
    assert.equal(sniffGltf(TEST_VRM_0).vrm, '0');
    const plain = readFileSync(join(ROOT, 'public', 'avatars', 'aumotion-head.glb'));
    assert.equal(sniffGltf(plain).vrm, null);
    assert.equal(sniffGltf(Buffer.from(JSON.stringify({ asset: { version: '2.0' }, extensionsUsed: ['VRMC_vrm'] }))).vrm, '1');
    const named = await load(new File([TEST_VRM_1], 'avatar.glb'));
    assert.equal(named.constructor.name, 'VrmRig', 'a VRM named .glb is a VRM');
    named.dispose();
    const glb = await load(new File([plain], 'avatar.vrm'));
    assert.ok(glb instanceof AvatarRig, 'a plain GLB named .vrm is a glTF avatar');
    glb.dispose();
    // VRM extensions three-vrm cannot read (no humanoid): a coded PARSE, not a crash
    const broken = Buffer.from(TEST_VRM_1);
    const text = broken.subarray(20, 20 + broken.readUInt32LE(12));
    text.write(text.toString('latin1').replace('"humanoid":{"humanBones":{"hips"', '"humanoid":{"humanBones":{"xxxx"'), 'latin1');
    await assert.rejects(load(broken), (e) => e instanceof AumotionError && e.code === 'PARSE' && /could not be read/.test(e.message));
  });

  test('the preset mapping (vrmExpressionMap.js): formulas, and perfect sync turns presets off', () => {
    const w = new Float32Array(VRM_PRESETS.length);
    const get = (name) => +w[VRM_PRESETS.indexOf(name)].toFixed(4);
    const all = { blink: true, blinkSides: true, relaxed: true };
    vrmPresetWeights(aus({ eyeBlinkLeft: 1, eyeBlinkRight: 0.6 }), w, all);
    assert.deepEqual([get('blink'), get('blinkLeft'), get('blinkRight')], [0.6, 0.4, 0]);
    vrmPresetWeights(aus({ eyeBlinkLeft: 1, eyeBlinkRight: 0.6 }), w, { blink: false, blinkSides: true, relaxed: true });
    assert.deepEqual([get('blink'), get('blinkLeft'), get('blinkRight')], [0, 1, 0.6]);
    vrmPresetWeights(aus({ jawOpen: 1 }), w, all);
    assert.deepEqual(['aa', 'ih', 'ou', 'ee', 'oh'].map(get), [1, 0, 0, 0, 0]);
    vrmPresetWeights(aus({ mouthPucker: 1 }), w, all);
    assert.deepEqual(['aa', 'ih', 'ou', 'ee', 'oh'].map(get), [0, 0, 1, 0, 0]);
    vrmPresetWeights(aus({ jawOpen: 1, mouthPucker: 1 }), w, all);
    assert.equal(get('oh'), 1);
    vrmPresetWeights(aus({ mouthStretchLeft: 1, mouthStretchRight: 1 }), w, all);
    assert.equal(get('ih'), 1);
    vrmPresetWeights(aus({ jawOpen: 0.5, mouthPucker: 0.3, mouthStretchLeft: 0.4, mouthStretchRight: 0.2 }), w, all);
    assert.ok(['aa', 'ih', 'ou', 'ee', 'oh'].map(get).reduce((s, v) => s + v) <= 1 + 1e-6, 'the visemes sum to at most 1');
    vrmPresetWeights(aus({ mouthSmileLeft: 1, mouthSmileRight: 1 }), w, all);
    assert.deepEqual([get('happy'), get('relaxed'), get('ih')], [1, 0, 0.5]);
    vrmPresetWeights(aus({ mouthSmileLeft: 1, mouthSmileRight: 1, eyeBlinkLeft: 1, eyeBlinkRight: 1 }), w, all);
    assert.deepEqual([get('happy'), get('relaxed')], [0, 1]);
    vrmPresetWeights(aus({ browDownLeft: 1, browDownRight: 1, noseSneer: 1 }), w, all);
    assert.equal(get('angry'), 1);
    vrmPresetWeights(aus({ mouthFrown: 1 }), w, all);
    assert.equal(get('sad'), 0.75);
    vrmPresetWeights(aus({ eyeWideLeft: 1, eyeWideRight: 1, browOuterUpLeft: 1, browOuterUpRight: 1, jawOpen: 1 }), w, all);
    assert.equal(get('surprised'), 1);
    const plan = planVrmPresets(['blink', 'aa', 'happy', 'sad'], ['eyeBlinkLeft', 'eyeBlinkRight']);
    assert.deepEqual(plan.presets, ['aa', 'happy', 'sad'], 'ARKit blinks turn the blink preset off');
    assert.ok(!plan.shows.includes('eyeBlinkLeft') && plan.shows.includes('jawOpen') && plan.shows.includes('mouthFrown'));
  });

  for (const [name, bytes] of [['test VRM 1.0', TEST_VRM_1], ['test VRM 0.x', TEST_VRM_0]]) {
    test(`${name}: presets, a perfect-sync expression and perfect-sync morph targets; mirror; head pose on neck + head`, async () => {
      const rig = await load(bytes);
      assert.equal(rig.constructor.name, 'VrmRig');
      assert.equal(rig.vrmVersion, name.endsWith('1.0') ? '1' : '0');
      assert.deepEqual(rig.supported, [...AU_NAMES], 'all 24 AUs');
      const presets = rig.drives.filter((d) => d.source === 'preset').map((d) => d.name);
      assert.deepEqual(presets, ['blink', 'blinkLeft', 'blinkRight', 'aa', 'happy']);
      assert.ok(rig.drives.some((d) => d.source === 'cheekPuff' && d.kind === 'expression'), 'the ARKit-named custom expression');
      assert.ok(rig.drives.some((d) => d.source === 'browDownLeft' && d.kind === 'morph'), 'ARKit morph targets no expression binds');
      assert.ok(!rig.drives.some((d) => d.kind === 'morph' && ['eyeBlinkLeft', 'jawOpen', 'mouthSmileLeft', 'cheekPuff'].includes(d.name)), 'targets an expression binds are left to the expression');
      const face = rig.meshes.find((m) => m.morphTargetDictionary?.jawOpen !== undefined);
      const infl = (target) => face.morphTargetInfluences[face.morphTargetDictionary[target]];

      rig.apply(aus({ eyeBlinkLeft: 1, eyeBlinkRight: 1, jawOpen: 0.7, browDownLeft: 0.3, cheekPuff: 0.5 }), null, 0);
      assert.equal(expr(rig, 'blink').weight, 1);
      assert.equal(expr(rig, 'blinkLeft').weight, 0);
      assert.ok(Math.abs(expr(rig, 'aa').weight - 0.7) < 1e-6);
      assert.ok(Math.abs(infl('jawOpen') - 0.7) < 1e-6, 'vrm.update applied aa to its morph target');
      assert.equal(infl('eyeBlinkLeft'), 1);
      assert.ok(Math.abs(infl('browDownLeft') - 0.3) < 1e-6);
      assert.ok(Math.abs(infl('cheekPuff') - 0.5) < 1e-6);
      rig.apply(aus({ eyeBlinkLeft: 1, mouthSmileLeft: 2, mouthSmileRight: NaN }), null, 0);
      assert.deepEqual([expr(rig, 'blink').weight, expr(rig, 'blinkLeft').weight, expr(rig, 'blinkRight').weight], [0, 1, 0]);
      assert.equal(expr(rig, 'happy').weight, 0.5, 'clamped: (1 + 0) / 2');
      rig.mirror = true;
      rig.apply(aus({ eyeBlinkLeft: 1, browDownLeft: 0.3 }), null, 0);
      assert.deepEqual([expr(rig, 'blinkLeft').weight, expr(rig, 'blinkRight').weight], [0, 1], 'mirror: the subject\'s left eye closes the avatar\'s right');
      assert.ok(Math.abs(infl('browDownRight') - 0.3) < 1e-6 && infl('browDownLeft') === 0);
      rig.mirror = false;

      // The pose in the root frame: the raw head turns by the whole pose, the neck by NECK_SHARE of it.
      const head = rig.vrm.humanoid.getRawBoneNode('head'), neck = rig.vrm.humanoid.getRawBoneNode('neck');
      rig.reset();
      const restHead = rootQuaternion(rig, head), restNeck = rootQuaternion(rig, neck);
      const headPos = head.getWorldPosition(new THREE.Vector3());
      for (const [ypr, mirror] of [[[20, 0, 0], false], [[15, -10, 8], false], [[-30, 12, -5], true]]) {
        const [yaw, pitch, roll] = ypr.map((d) => (d * Math.PI) / 180);
        const q = new THREE.Quaternion().setFromEuler(new THREE.Euler(-pitch, yaw, roll, 'YXZ'));
        rig.mirror = mirror;
        rig.apply(null, { quaternion: q.toArray(), ok: true }, 0);
        const want = mirror ? new THREE.Quaternion(q.x, -q.y, -q.z, q.w) : q;
        assert.ok(Math.abs(rootQuaternion(rig, head).dot(want.clone().multiply(restHead))) > 1 - 1e-6, `head ${ypr} mirror=${mirror}`);
        const part = new THREE.Quaternion().slerp(want, 0.4);
        assert.ok(Math.abs(rootQuaternion(rig, neck).dot(part.multiply(restNeck))) > 1 - 1e-6, `neck ${ypr}`);
      }
      // yaw > 0 (the subject turns to their left): the face turns toward the avatar's own left (+x)
      rig.mirror = false;
      rig.apply(null, { yawPitchRoll: [30, 0, 0] }, 0);
      const forward = new THREE.Vector3(0, 0, 1).applyQuaternion(rootQuaternion(rig, head).multiply(restHead.clone().invert()));
      assert.ok(forward.x > 0.4, `forward after yaw 30: ${forward.toArray()}`);
      rig.apply(null, { ok: false }, 0);
      assert.ok(Math.abs(rootQuaternion(rig, head).dot(restHead)) > 1 - 1e-9, 'ok: false is the rest pose');
      assert.ok(head.getWorldPosition(new THREE.Vector3()).distanceTo(headPos) < 1e-6);
      // frame(): the camera looks at the face from +z
      const cam = rig.frame(new THREE.PerspectiveCamera(25, 1, 0.01, 100));
      assert.ok(cam.position.z > rig.faceBox.max.z, 'the camera is in front of the face');
      rig.dispose();
    });
  }

  test('Godette (VRM 1.0 and 0.x): the presets bind, with the same supported AUs', { skip: GODETTE_1.skip || GODETTE_0.skip }, async () => {
    const want = ['eyeBlinkLeft', 'eyeBlinkRight', 'browDownLeft', 'browDownRight', 'jawOpen', 'mouthSmileLeft', 'mouthSmileRight', 'mouthStretchLeft', 'mouthStretchRight', 'mouthFrown', 'mouthPucker', 'noseSneer'];
    for (const file of [GODETTE_1, GODETTE_0]) {
      const rig = await load(file.path);
      assert.deepEqual(rig.supported, want, file.path);
      assert.deepEqual(rig.drives.map((d) => d.name), ['blink', 'blinkLeft', 'blinkRight', 'aa', 'ih', 'ou', 'ee', 'oh', 'happy', 'angry', 'sad', 'relaxed'], 'surprised has no binds in the 1.0 file, none in 0.x');
      rig.apply(aus({ jawOpen: 1 }), { yawPitchRoll: [10, 0, 0] }, 1 / 30);
      assert.ok(rig.meshes.some((m) => m.morphTargetInfluences.some((v) => v > 0.5)), 'jawOpen moves a morph target');
      assert.ok(rig.vrm.springBoneManager, 'spring bones are loaded (updated by vrm.update)');
      rig.dispose();
    }
  });

  test('01_Crimsom_Avatar (no expressions): loads, reports every AU missing with a warning, only the head turns', { skip: CRIMSOM.skip }, async () => {
    const rig = await load(CRIMSOM.path);
    assert.deepEqual(rig.supported, []);
    assert.deepEqual(rig.missing, [...AU_NAMES]);
    assert.match(rig.warning, /no VRM expressions/);
    rig.apply(aus({ jawOpen: 1, eyeBlinkLeft: 1 }), { yawPitchRoll: [20, 0, 0] }, 1 / 30);
    const head = rig.vrm.humanoid.getRawBoneNode('head');
    rig.object3d.updateMatrixWorld(true);
    assert.ok(rig.vrm.humanoid.getNormalizedBoneNode('head').quaternion.y !== 0, 'the head turns');
    assert.ok(head);
    rig.dispose();
  });

  test('isBinary and override: three-vrm applies the conformance samples\' rules (happy overrides blink)', { skip: OVERRIDES.skip || OVERRIDDEN.skip }, async () => {
    for (const file of [OVERRIDES, OVERRIDDEN]) {
      const rig = await load(file.path);
      // Their expressions move UVs: the state of every texture transform is what they show.
      const state = () => { const s = []; rig.object3d.traverse((o) => { if (o.material?.map) s.push(...o.material.map.offset.toArray(), ...o.material.map.repeat.toArray()); }); return s.map((v) => +v.toFixed(4)).join(','); };
      rig.apply(null, null, 0);
      const neutral = state();
      rig.apply(aus({ eyeBlinkLeft: 1, eyeBlinkRight: 1 }), null, 0);
      const blink = state();
      assert.notEqual(blink, neutral, 'blink shows');
      rig.apply(aus({ mouthSmileLeft: 1, mouthSmileRight: 1 }), null, 0);
      const happy = state();
      assert.notEqual(happy, neutral, 'happy shows');
      rig.apply(aus({ mouthSmileLeft: 1, mouthSmileRight: 1, eyeBlinkLeft: 1, eyeBlinkRight: 1 }), null, 0);
      assert.equal(state(), happy, `${file.path}: with happy at 1, blink is overridden`);
      rig.dispose();
    }
    // isBinary happy (Overrides): at 0.4 it is off, so it neither shows nor blocks the blink
    const rig = await load(OVERRIDES.path);
    rig.apply(aus({ eyeBlinkLeft: 1, eyeBlinkRight: 1 }), null, 0);
    const blink = rig.vrm.expressionManager.getExpression('blink').outputWeight;
    rig.apply(aus({ mouthSmileLeft: 0.4, mouthSmileRight: 0.4, eyeBlinkLeft: 1, eyeBlinkRight: 1 }), null, 0);
    assert.equal(rig.vrm.expressionManager.getExpression('happy').outputWeight, 0, 'isBinary: 0.4 -> 0');
    assert.equal(rig.vrm.expressionManager.getExpression('blink').outputWeight, blink);
    rig.dispose();
  });

  test('exportAnimationGlb with a VRM avatar: UNSUPPORTED, with a message that says what to do', async () => {
    const frames = [{ index: 0, time: 0, face: true, aus: new Array(24).fill(0), pose: { quaternion: [0, 0, 0, 1] } }];
    for (const avatar of [TEST_VRM_1, TEST_VRM_0]) {
      await assert.rejects(exportAnimationGlb({ avatar, frames, fps: 30 }), (e) => e instanceof AumotionError && e.code === 'UNSUPPORTED' && /VRM .*\.json or \.csv/.test(e.message));
    }
  });
});

// ---------------------------------------------------------------------------------------------
// Headless Chromium, through <aumotion-avatar>.

const SIZE = 256;
const TEST_PAGE = `<!doctype html>
<html><head><meta charset="utf-8"><link rel="icon" href="data:,">
<script type="importmap">${JSON.stringify(IMPORT_MAP)}</script>
<style>body { margin: 0; background: #000 } aumotion-avatar { width: ${SIZE}px; height: ${SIZE}px; --aumotion-background: #000; border-radius: 0 }</style>
</head><body>
<aumotion-avatar id="avatar" worker="off"></aumotion-avatar>
<script type="module">
import * as THREE from 'three';
import { defineAumotionAvatar } from '/web/src/aumotionAvatarElement.js';
import { movedVertexBox } from '/web/src/avatarScene.js';
defineAumotionAvatar();
const el = document.getElementById('avatar');
const grab = document.createElement('canvas');
grab.width = grab.height = ${SIZE};
const ctx = grab.getContext('2d', { willReadFrequently: true });
const toBase64 = (bytes) => { let s = ''; for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000)); return btoa(s); };
const fromBase64 = (b64) => Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
const v = new THREE.Vector3();
function rectOf(box) {
  const cam = el._view.camera, xs = [], ys = [];
  el.rig.object3d.updateMatrixWorld(true);
  for (let i = 0; i < 8; i++) {
    v.set(i & 1 ? box.max.x : box.min.x, i & 2 ? box.max.y : box.min.y, i & 4 ? box.max.z : box.min.z).applyMatrix4(el.rig.object3d.matrixWorld).project(cam);
    xs.push((v.x + 1) / 2 * ${SIZE}); ys.push((1 - v.y) / 2 * ${SIZE});
  }
  return { x0: Math.min(...xs), y0: Math.min(...ys), x1: Math.max(...xs), y1: Math.max(...ys) };
}
// The screen rectangle of the vertices an expression's morph binds move.
function exprRect(names) {
  const targets = names.flatMap((n) => el.rig.vrm.expressionManager.getExpression(n)?.binds ?? [])
    .flatMap((b) => (b.primitives ?? []).map((mesh) => ({ mesh, target: b.index })));
  const box = movedVertexBox(el.rig.object3d, targets);
  return box && rectOf(box);
}
window.vrmTest = {
  /** Loads through the element: setAvatar(File) or the src attribute; resolves the avatarload detail. */
  async load({ url, base64, name, via }) {
    if (via === 'src') {
      const loaded = new Promise((resolve) => el.addEventListener('avatarload', (e) => resolve(e.detail), { once: true }));
      el.setAttribute('src', url);
      const detail = await loaded;
      return { ...detail, kind: el.rig.constructor.name };
    }
    const detail = await el.setAvatar(new File([fromBase64(base64)], name));
    return { ...detail, kind: el.rig.constructor.name };
  },
  info() {
    return { kind: el.rig.constructor.name, warning: el.rig.warning ?? null, face: rectOf(el.rig.faceBox), head: rectOf(el.rig.headBox),
      eyes: exprRect(['blink', 'blinkLeft', 'blinkRight']), mouth: exprRect(['aa']),
      canvas: [el._view.renderer.domElement.width, el._view.renderer.domElement.height] };
  },
  /** Poses the avatar (spring bones from rest, 20 steps of 1/30 s), draws it through the element and returns its RGBA pixels. */
  render({ aus = null, pose = null, mirror = false }) {
    el.mirror = mirror;
    el.rig.mirror = mirror;
    const a = aus && Float32Array.from(aus);
    el.rig.vrm.springBoneManager?.reset(); // the same hair for the same pose: every render starts the springs from rest
    for (let i = 0; i < 20; i++) el.rig.apply(a, pose, 1 / 30);
    el.applyPose(a, pose);
    ctx.clearRect(0, 0, ${SIZE}, ${SIZE});
    ctx.drawImage(el._view.renderer.domElement, 0, 0, ${SIZE}, ${SIZE});
    const data = ctx.getImageData(0, 0, ${SIZE}, ${SIZE}).data;
    return toBase64(new Uint8Array(data.buffer));
  },
};
window.vrmReady = true;
</script></body></html>`;

/** |a - b| (mean RGB, over pixels that differ by more than 8): total, share inside the rects `r`, pixels changed in `r[0]`, centroid x. */
function diffStats(a, b, r) {
  const rects = r ? [r].flat() : [];
  const within = (q, x, y) => x >= q.x0 && x < q.x1 && y >= q.y0 && y < q.y1;
  let total = 0, inside = 0, sx = 0, n = 0, nFirst = 0;
  for (let y = 0; y < SIZE; y++) {
    for (let x = 0; x < SIZE; x++) {
      const i = (y * SIZE + x) * 4;
      const d = (Math.abs(a[i] - b[i]) + Math.abs(a[i + 1] - b[i + 1]) + Math.abs(a[i + 2] - b[i + 2])) / 3;
      if (d <= 8) continue;
      total += d; sx += d * x; n++;
      if (rects.some((q) => within(q, x, y))) inside += d;
      if (rects.length && within(rects[0], x, y)) nFirst++;
    }
  }
  return { total, n, nFirst, share: total ? inside / total : 0, cx: total ? sx / total : NaN };
}

/** The shift (dx, dy) px for which a(x, y) best matches b(x - dx, y - dy) over the changed pixels of r. */
function bestShift(a, b, r, max = 32) {
  const lum = (img, i) => img[i] * 0.3 + img[i + 1] * 0.59 + img[i + 2] * 0.11;
  const changed = [];
  for (let y = Math.max(max, Math.round(r.y0)); y < Math.min(SIZE - max, Math.round(r.y1)); y++) {
    for (let x = Math.max(max, Math.round(r.x0)); x < Math.min(SIZE - max, Math.round(r.x1)); x++) {
      const i = (y * SIZE + x) * 4;
      if (Math.abs(lum(a, i) - lum(b, i)) > 4) changed.push([x, y]);
    }
  }
  let best = [0, 0], bestErr = Infinity;
  for (let dy = -max; dy <= max; dy++) {
    for (let dx = -max; dx <= max; dx++) {
      let err = 0;
      for (const [x, y] of changed) err += Math.abs(lum(a, (y * SIZE + x) * 4) - lum(b, ((y - dy) * SIZE + x - dx) * 4));
      if (err < bestErr - 1e-9) { bestErr = err; best = [dx, dy]; }
    }
  }
  return best;
}

const grow = (r, px) => ({ x0: r.x0 - px, x1: r.x1 + px, y0: r.y0 - px, y1: r.y1 + px });
const decode = (b64) => new Uint8Array(Buffer.from(b64, 'base64'));

/** A contact sheet of labelled renders (PNG). */
function saveSheet(file, shots) {
  const cols = shots.length, png = new PNG({ width: cols * SIZE, height: SIZE });
  shots.forEach(({ rgba }, k) => {
    for (let y = 0; y < SIZE; y++) for (let x = 0; x < SIZE; x++) {
      const s = (y * SIZE + x) * 4, d = (y * cols * SIZE + k * SIZE + x) * 4;
      for (let c = 0; c < 3; c++) png.data[d + c] = rgba[s + c];
      png.data[d + 3] = 255;
    }
  });
  writeFileSync(join(OUT, file), PNG.sync.write(png));
}

const MODELS = [
  { name: 'test-vrm1', bytes: TEST_VRM_1, via: 'src', url: '/_vrm/test-vrm1.vrm', skip: false },
  { name: 'test-vrm0', bytes: TEST_VRM_0, via: 'setAvatar', skip: false },
  { name: 'godette-vrm1', path: GODETTE_1.path, via: 'setAvatar', skip: GODETTE_1.skip },
  { name: 'godette-vrm0', path: GODETTE_0.path, via: 'src', url: '/_vrm/godette-vrm0.vrm', skip: GODETTE_0.skip },
];

describe('VRM rendered through <aumotion-avatar> in headless Chromium', { skip: SKIP_CHROMIUM }, () => {
  let server, browser, page;
  const pageErrors = [];
  before(async () => {
    const routes = { '/_vrm/page.html': { body: Buffer.from(TEST_PAGE), type: 'text/html' } };
    for (const m of MODELS) if (m.url && !m.skip) routes[m.url] = m.bytes ?? readFileSync(m.path);
    server = await serveRepo(routes);
    browser = await launchChromium();
    page = await browser.newPage({ deviceScaleFactor: 1 });
    page.on('pageerror', (e) => pageErrors.push(e.message));
    await page.goto(server.url('/_vrm/page.html'));
    await page.waitForFunction(() => window.vrmReady === true && document.getElementById('avatar').rig, null, { timeout: 120_000 });
    mkdirSync(OUT, { recursive: true });
  });
  after(async () => {
    await browser?.close();
    server?.close();
  });

  test('the default avatar does not load three-vrm', async () => {
    const kind = await page.evaluate(() => document.getElementById('avatar').rig.constructor.name);
    assert.equal(kind, 'AvatarRig');
    assert.ok(!server.requests.some((p) => p.includes('three-vrm') || p.endsWith('/vrmRig.js')), 'no three-vrm request for the default avatar');
  });

  for (const model of MODELS) {
    test(`${model.name}: loads via ${model.via}; blink in the eyes, jaw and smile in the mouth, left eye on the right, yaw turns the face`, { skip: model.skip, timeout: 180_000 }, async () => {
      const bytes = model.bytes ?? readFileSync(model.path);
      const loaded = await page.evaluate((m) => window.vrmTest.load(m), { via: model.via, url: model.url, name: `${model.name}.vrm`, base64: model.via === 'src' ? null : Buffer.from(bytes).toString('base64') });
      assert.equal(loaded.kind, 'VrmRig', JSON.stringify(loaded));
      assert.ok(loaded.supported.includes('eyeBlinkLeft') && loaded.supported.includes('jawOpen') && loaded.supported.includes('mouthSmileLeft'), loaded.supported.join());
      const info = await page.evaluate(() => window.vrmTest.info());
      assert.deepEqual(info.canvas, [SIZE, SIZE]);
      const render = async (a, pose = null, mirror = false) => decode(await page.evaluate((o) => window.vrmTest.render(o), { aus: a && Array.from(a), pose, mirror }));
      const neutral = await render(null);
      const shots = [{ label: 'neutral', rgba: neutral }];
      const faceWidth = info.face.x1 - info.face.x0;
      // Where the model's own blink and aa expressions move its vertices, with a margin.
      const eyes = grow(info.eyes, 0.1 * faceWidth), mouth = grow(info.mouth, 0.12 * faceWidth);
      const problems = [];
      const check = async (label, a, region, { side, mirror = false } = {}) => {
        const img = await render(a, null, mirror);
        shots.push({ label, rgba: img });
        const s = diffStats(img, neutral, region);
        console.log(`# ${model.name} ${label}: ${s.n} px changed (${s.nFirst} in ${Array.isArray(region) ? 'the mouth' : 'its region'}), ${(s.share * 100).toFixed(0)}% in its region, centroid x ${s.cx.toFixed(0)} (face centre ${((info.face.x0 + info.face.x1) / 2).toFixed(0)})`);
        if (!(s.n > 15)) problems.push(`${label}: only ${s.n} pixels change`);
        if (!(s.share > 0.8)) problems.push(`${label}: ${(s.share * 100).toFixed(0)}% of the change is in its region`);
        if (!(s.nFirst > 15)) problems.push(`${label}: only ${s.nFirst} pixels change in ${Array.isArray(region) ? 'the mouth' : 'its region'}`);
        if (side) {
          const centre = (info.face.x0 + info.face.x1) / 2;
          const right = s.cx > centre + 0.03 * faceWidth, left = s.cx < centre - 0.03 * faceWidth;
          if (side === 'right' ? !right : !left) problems.push(`${label}: the change (centroid x ${s.cx.toFixed(0)}) is not on the viewer's ${side} of ${centre.toFixed(0)}`);
        }
      };
      await check('blink', aus({ eyeBlinkLeft: 1, eyeBlinkRight: 1 }), eyes);
      await check('jawOpen', aus({ jawOpen: 1 }), mouth);
      // A smile is `happy` (and some `ih`): the mouth must change; a model's happy may move its eyes too (Godette's looks up).
      await check('smile', aus({ mouthSmileLeft: 1, mouthSmileRight: 1 }), [mouth, eyes]);
      await check('eyeBlinkLeft', aus({ eyeBlinkLeft: 1 }), eyes, { side: 'right' });
      await check('eyeBlinkLeft mirror', aus({ eyeBlinkLeft: 1 }), eyes, { side: 'left', mirror: true });
      // The head turn: the face's pixels move toward the viewer's right for yaw > 0 (left when mirrored), up for pitch > 0.
      const faceRect = grow(info.face, 0.15);
      for (const [label, pose, mirror, expect] of [['yaw +20', [20, 0, 0], false, 'right'], ['yaw +20 mirror', [20, 0, 0], true, 'left'], ['pitch +15', [0, 15, 0], false, 'up']]) {
        const img = await render(null, { yawPitchRoll: pose }, mirror);
        shots.push({ label, rgba: img });
        const [dx, dy] = bestShift(img, neutral, faceRect);
        console.log(`# ${model.name} ${label}: the face moves (${dx}, ${dy}) px`);
        const ok = expect === 'right' ? dx >= 2 : expect === 'left' ? dx <= -2 : dy <= -2;
        if (!ok) problems.push(`${label}: the face moved (${dx}, ${dy}) px, expected it to move ${expect}`);
      }
      saveSheet(`vrm-${model.name}.png`, shots);
      assert.deepEqual(problems, [], `${model.name} (contact sheet: tests/output/vrm-${model.name}.png: ${shots.map((s) => s.label).join(', ')})`);
    });
  }

  test('01_Crimsom_Avatar in the element: loads without an error, every AU missing, a warning', { skip: CRIMSOM.skip }, async () => {
    const loaded = await page.evaluate((b) => window.vrmTest.load({ base64: b, name: 'crimsom.vrm', via: 'setAvatar' }), readFileSync(CRIMSOM.path).toString('base64'));
    assert.equal(loaded.kind, 'VrmRig');
    assert.deepEqual(loaded.supported, []);
    assert.equal(loaded.missing.length, 24);
    const info = await page.evaluate(() => window.vrmTest.info());
    assert.match(info.warning, /no VRM expressions/);
    const rgba = decode(await page.evaluate(() => window.vrmTest.render({ aus: new Array(24).fill(1), pose: { yawPitchRoll: [15, 0, 0] } })));
    assert.ok(rgba.some((v, i) => i % 4 === 3 && v > 0), 'it renders');
  });

  test('no page errors', () => {
    assert.deepEqual(pageErrors, []);
  });
});

// ---------------------------------------------------------------------------------------------
// End to end: the built page, a fake camera, a VRM picked in the avatar picker.

const CAMERA_CLIP = join(SHARED, 'videos', 'liveportrait_driving--d0.mp4');
const TALKING_CLIP = join(SHARED, 'videos', 'spectre_lrs3--00002.mp4');
const SKIP_E2E = SKIP_CHROMIUM || SKIP_FFMPEG || [CAMERA_CLIP, TALKING_CLIP].map((p) => !existsSync(p) && `needs ${p}`).find(Boolean) || false;

test('the page: a VRM 1.0 and a VRM 0.x picked in #avatar-file follow the camera (blink, mouth, smile)', { skip: SKIP_E2E, timeout: 2_700_000 }, async () => {
  const tmp = mkdtempSync(join(tmpdir(), 'aumotion-vrm-e2e-'));
  const site = join(tmp, 'site');
  const build = spawnSync('npm', ['run', 'build', '--', '--outDir', site, '--logLevel', 'error'], { cwd: ROOT, encoding: 'utf8' });
  assert.equal(build.status, 0, `npm run build: ${build.stderr}`);
  const y4m = join(tmp, 'camera.y4m');
  // 5 s of the LivePortrait driving clip (smiles, blinks), then 6 s of a talking head (the jaw opens).
  const fit = 'scale=640:480:force_original_aspect_ratio=decrease,pad=640:480:(ow-iw)/2:(oh-ih)/2,fps=25,setsar=1';
  const ff = spawnSync('ffmpeg', ['-v', 'error', '-y', '-i', CAMERA_CLIP, '-i', TALKING_CLIP, '-filter_complex',
    `[0:v]trim=0:5,setpts=PTS-STARTPTS,${fit}[a];[1:v]trim=0:6,setpts=PTS-STARTPTS,${fit}[b];[a][b]concat=n=2:v=1[v]`, '-map', '[v]', '-pix_fmt', 'yuv420p', y4m]);
  assert.equal(ff.status, 0, String(ff.stderr));
  const models = [['test-vrm1', TEST_VRM_1], ['test-vrm0', TEST_VRM_0]];
  if (!GODETTE_1.skip) models.push(['godette-vrm1', readFileSync(GODETTE_1.path)]);
  if (!GODETTE_0.skip) models.push(['godette-vrm0', readFileSync(GODETTE_0.path)]);
  for (const [name, bytes] of models) writeFileSync(join(tmp, `${name}.vrm`), bytes);
  const server = await serveRepo({}, { root: site });
  const browser = await launchChromium(['--use-fake-device-for-media-stream', '--use-fake-ui-for-media-stream', `--use-file-for-fake-video-capture=${y4m}`]);
  const pageErrors = [];
  try {
    const context = await browser.newContext({ viewport: { width: 1280, height: 1100 } });
    await context.grantPermissions(['camera'], { origin: new URL(server.url('/')).origin });
    const page = await context.newPage();
    page.on('pageerror', (e) => pageErrors.push(e.message));
    await page.addInitScript(() => {
      window.__vrm = [];
      document.addEventListener('frame', (e) => {
        const rig = e.target.rig;
        if (!rig?.vrm || !e.detail.face) return;
        const em = rig.vrm.expressionManager;
        const value = (n) => em.getExpression(n)?.weight ?? 0;
        const canvas = e.target.shadowRoot.querySelector('canvas');
        window.__vrm.push({ model: rig.vrmVersion, jawAu: e.detail.aus?.[8] ?? 0, mouth: Math.max(value('aa'), value('oh'), value('ee')), blink: Math.max(value('blink'), value('blinkLeft'), value('blinkRight')), aa: value('aa'), happy: value('happy'),
          influences: rig.meshes.flatMap((m) => Array.from(m.morphTargetInfluences)), w: canvas.width });
      });
    });
    await page.goto(server.url('/'));
    await page.waitForFunction(() => /^Ready/.test(document.getElementById('status').textContent), null, { timeout: 120_000 });
    await page.click('#start');
    for (const [name] of models) {
      await page.evaluate(() => { window.__vrm = []; });
      await page.setInputFiles('#avatar-file', join(tmp, `${name}.vrm`));
      await page.waitForFunction(() => window.__vrm.length >= 220, null, { timeout: 600_000 }); // into the talking part of the clip
      await page.screenshot({ path: join(OUT, `vrm-page-${name}.png`) });
      // Frames of this avatar only (frames of the previous one may arrive while it loads).
      const all = await page.evaluate(() => window.__vrm), last = all[all.length - 1];
      const frames = all.filter((f) => f.model === last.model && f.influences.length === last.influences.length);
      assert.ok(frames.length >= 150, `${name}: ${frames.length} frames`);
      const range = (k) => Math.max(...frames.map((f) => f[k])) - Math.min(...frames.map((f) => f[k]));
      let morphRange = 0;
      for (let k = 0; k < frames[0].influences.length; k++) {
        const v = frames.map((f) => f.influences[k]);
        morphRange = Math.max(morphRange, Math.max(...v) - Math.min(...v));
      }
      console.log(`# page ${name}: ${frames.length} camera frames; ranges blink ${range('blink').toFixed(2)}, aa ${range('aa').toFixed(2)} (aa/oh/ee ${range('mouth').toFixed(2)}, jawOpen AU ${range('jawAu').toFixed(2)}), happy ${range('happy').toFixed(2)}, morph influences ${morphRange.toFixed(2)}`);
      assert.ok(range('blink') > 0.2, `${name}: the blink expressions follow the camera`);
      assert.ok(range('mouth') > 0.05, `${name}: the open mouth (aa/oh/ee) follows the camera`);
      assert.ok(range('happy') > 0.05, `${name}: the smile (happy) follows the camera`);
      assert.ok(morphRange > 0.2, `${name}: its morph targets move`);
      const infoText = await page.textContent('#avatar-info');
      assert.doesNotMatch(infoText, /cannot show: eyeBlinkLeft/, infoText);
    }
    assert.deepEqual(pageErrors, []);
  } finally {
    await browser.close();
    server.close();
    rmSync(tmp, { recursive: true, force: true });
  }
});
