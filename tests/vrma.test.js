// The VRM Animation (.vrma) export: web/src/vrmaExporter.js (exportAnimationVrma), the 'vrma'
// download (takeDownload.js, the worker's download), `aumotion export -o out.vrma`.
//
// Node: the file passes gltf-validator with 0 errors; its VRMC_vrm_animation extension (spec 1.0:
// humanoid in the T-pose with the required bones + neck, the 13 presets, the ARKit-named custom
// expressions), one key per track frame at the track's times; the values: the head pose split
// neck/head as vrmRig.js (NECK_SHARE), the presets through vrmExpressionMap.js, the custom
// expressions = the AUs; mirror; a face gap holds then eases exactly as the .glb's curves; the
// `expressions` option; errors; exportAnimationGlb's UNSUPPORTED points to the .vrma; downloadTake's
// 'vrma'; the CLI (`export track.json -o out.vrma`).
// Headless Chromium: @pixiv/three-vrm-animation loads the .vrma and plays it on the two built test
// VRMs (1.0 and 0.x, models/avatar/build_test_vrm.js) and on ../shared's Godette (1.0, 0.x; skipped
// with a message when absent): blink, aa and happy move (the expressions and their morph targets)
// at the frames where the track has them, and the raw head bone turns as the rig turns it for the
// same pose (plain and mirrored).
// The page (the production build, a 10-frame synthetic face video): with a VRM picked in
// #avatar-file the downloads offer .vrma instead of .glb, and it downloads a .vrma of the video
// through the element and the worker; the default avatar brings the .glb buttons back.
import { test, describe, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import * as THREE from 'three';
import { Logger, WebIO } from '@gltf-transform/core';
import { ROOT, SHARED, SKIP_FFMPEG, faceFrames, ffmpeg } from './helpers/fixtures.js';
import { IMPORT_MAP, SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';
import { glbJson, validateGlb } from './helpers/gltf.js';
import { buildTestVrm } from '../models/avatar/build_test_vrm.js';
import { exportAnimationVrma, VRMA_CUSTOM_EXPRESSIONS } from '../web/src/vrmaExporter.js';
import { exportAnimationGlb } from '../web/src/animationExporter.js';
import * as api from '../web/src/index.js';
import { downloadTake, DOWNLOAD_FORMATS } from '../web/src/takeDownload.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { AU_NAMES } from '../web/src/auNames.js';
import { NECK_SHARE, VRM_PRESETS } from '../web/src/vrmExpressionMap.js';
import { fillFaceGaps } from '../web/src/faceGaps.js';
import { trackDocument, trackToJson } from '../web/src/trackExport.js';

const VRM_DIR = join(SHARED, 'avatars', 'vrm');
const shared = (file) => ({ path: join(VRM_DIR, file), skip: existsSync(join(VRM_DIR, file)) ? false : `needs ${join(VRM_DIR, file)} (../shared is absent in a fresh clone)` });
const GODETTE_1 = shared('Godette_vrm1_converted.vrm');
const GODETTE_0 = shared('Godette_vrm_v4.vrm');
const TEST_VRM_1 = buildTestVrm({ version: '1' });
const TEST_VRM_0 = buildTestVrm({ version: '0' });

const at = (id) => AU_NAMES.indexOf(id);
const aus = (values = {}) => { const a = new Array(24).fill(0); for (const [id, v] of Object.entries(values)) a[at(id)] = v; return a; };
const ypr = (yaw, pitch, roll) => new THREE.Quaternion().setFromEuler(new THREE.Euler((-pitch * Math.PI) / 180, (yaw * Math.PI) / 180, (roll * Math.PI) / 180, 'YXZ')).toArray();

// A 2.4 s track at 25 fps (times from the track, starting at 0.5 s): neutral, a blink, an open jaw,
// a smile, a head turn, a left wink, then the face is lost for the last 20 frames (0.8 s: the hold and the ease).
const FPS = 25;
const PHASES = [
  ['neutral', 6, () => aus(), [0, 0, 0]],
  ['blink', 6, () => aus({ eyeBlinkLeft: 1, eyeBlinkRight: 1 }), [0, 0, 0]],
  ['jaw', 6, () => aus({ jawOpen: 1 }), [0, 0, 0]],
  ['smile', 6, () => aus({ mouthSmileLeft: 1, mouthSmileRight: 1 }), [0, 0, 0]],
  ['turn', 6, () => aus({ jawOpen: 0.4, cheekPuff: 0.5 }), [25, -10, 8]],
  ['wink', 10, () => aus({ eyeBlinkLeft: 1, mouthFrown: 0.6 }), [15, 5, 0]],
  ['gap', 20, null, null],
];
const FRAMES = [], PHASE_OF = [];
for (const [name, count, a, pose] of PHASES) {
  for (let k = 0; k < count; k++) {
    const i = FRAMES.length;
    PHASE_OF.push(name);
    FRAMES.push(a ? { index: i, time: 0.5 + i / FPS, face: true, aus: a(), pose: { quaternion: ypr(...pose) } } : { index: i, time: 0.5 + i / FPS, face: false, aus: null, pose: null });
  }
}
const frameOf = (phase, k = 2) => PHASE_OF.indexOf(phase) + k;

const quietIO = () => new WebIO().setLogger(new Logger(Logger.Verbosity.SILENT));
/** The .vrma's curves: { times, bones: { name: Float32Array (xyzw per key) }, expressions: { name: Float32Array (x per key) } }. */
async function readVrma(bytes) {
  const json = glbJson(bytes);
  const ext = json.extensions.VRMC_vrm_animation;
  const doc = await quietIO().readBinary(bytes);
  const nodes = doc.getRoot().listNodes();
  const byNode = new Map();
  const [anim] = doc.getRoot().listAnimations();
  let times = null;
  for (const ch of anim.listChannels()) {
    const s = ch.getSampler();
    times ??= s.getInput().getArray();
    assert.equal(s.getInput().getArray(), times, 'one time accessor for every channel');
    assert.equal(s.getInterpolation(), 'LINEAR');
    byNode.set(nodes.indexOf(ch.getTargetNode()), { path: ch.getTargetPath(), values: s.getOutput().getArray() });
  }
  const bones = {}, expressions = {};
  for (const [name, { node }] of Object.entries(ext.humanoid.humanBones)) if (byNode.has(node)) { assert.equal(byNode.get(node).path, 'rotation'); bones[name] = byNode.get(node).values; }
  for (const kind of ['preset', 'custom']) {
    for (const [name, { node }] of Object.entries(ext.expressions?.[kind] ?? {})) {
      const ch = byNode.get(node);
      assert.equal(ch.path, 'translation', `${name}: translation`);
      expressions[name] = ch.values.filter((_, k) => k % 3 === 0);
      assert.ok(ch.values.every((v, k) => k % 3 === 0 || v === 0), `${name}: y and z stay 0`);
    }
  }
  return { json, ext, nodes, times, bones, expressions };
}
const quatAt = (values, i) => new THREE.Quaternion().fromArray(values, i * 4);
const close = (a, b, eps = 1e-5) => Math.abs(a - b) <= eps;

describe('.vrma in Node', () => {
  let vrma, file;
  before(async () => {
    vrma = await exportAnimationVrma({ frames: FRAMES, fps: FPS });
    file = await readVrma(vrma);
  });

  test('gltf-validator: 0 errors, 0 warnings; the extension (spec 1.0): humanoid in the T-pose, 13 presets, the ARKit-named custom expressions', async () => {
    const report = await validateGlb(vrma);
    assert.equal(report.issues.numErrors, 0, JSON.stringify(report.issues.messages.filter((m) => m.severity === 0)));
    assert.equal(report.issues.numWarnings, 0, JSON.stringify(report.issues.messages.filter((m) => m.severity === 1)));
    const { json, ext, nodes } = file;
    assert.deepEqual(json.extensionsUsed, ['VRMC_vrm_animation']);
    assert.equal(json.extensionsRequired, undefined);
    assert.equal(ext.specVersion, '1.0');
    const required = ['hips', 'spine', 'head', 'leftUpperArm', 'leftLowerArm', 'leftHand', 'rightUpperArm', 'rightLowerArm', 'rightHand', 'leftUpperLeg', 'leftLowerLeg', 'leftFoot', 'rightUpperLeg', 'rightLowerLeg', 'rightFoot'];
    for (const bone of [...required, 'neck']) assert.ok(ext.humanoid.humanBones[bone], `humanBones.${bone}`);
    // The rest pose: no rotation anywhere, hips above the ground, head above the neck above the spine, left arm at +x.
    assert.ok(json.nodes.every((n) => !n.rotation && !n.scale && !n.matrix), 'no rest rotations');
    const world = (bone) => { const n = nodes[ext.humanoid.humanBones[bone].node]; return n.getWorldTranslation(); };
    assert.ok(world('hips')[1] > 0.5);
    assert.ok(world('head')[1] > world('neck')[1] && world('neck')[1] > world('spine')[1]);
    assert.ok(world('leftHand')[0] > 0.3 && world('rightHand')[0] < -0.3, 'T-pose: the model\'s left at +x');
    const head = nodes[ext.humanoid.humanBones.head.node], neck = nodes[ext.humanoid.humanBones.neck.node];
    assert.equal(head.getParentNode(), neck);
    assert.deepEqual(Object.keys(ext.expressions.preset), [...VRM_PRESETS]);
    assert.deepEqual(Object.keys(ext.expressions.custom), [...VRMA_CUSTOM_EXPRESSIONS]);
    assert.equal(VRMA_CUSTOM_EXPRESSIONS.length, 28, '24 AUs, the four unsided ones as Left + Right');
    assert.ok(['eyeBlinkLeft', 'jawOpen', 'cheekPuff', 'mouthFrownLeft', 'mouthFrownRight', 'noseSneerLeft'].every((n) => VRMA_CUSTOM_EXPRESSIONS.includes(n)));
    assert.ok(!VRMA_CUSTOM_EXPRESSIONS.some((n) => VRM_PRESETS.includes(n)), 'no custom expression has a preset\'s name');
    assert.deepEqual(Object.keys(file.bones).sort(), ['head', 'neck'], 'only the neck and the head are animated');
    assert.equal(api.exportAnimationVrma, exportAnimationVrma, 'a root export');
  });

  test('one key per track frame, at the track\'s times', () => {
    assert.equal(file.times.length, FRAMES.length);
    FRAMES.forEach((f, i) => assert.ok(close(file.times[i], f.time, 1e-6), `key ${i}: ${file.times[i]} vs ${f.time}`));
    for (const values of [...Object.values(file.bones)]) assert.equal(values.length, FRAMES.length * 4);
    for (const values of Object.values(file.expressions)) assert.equal(values.length, FRAMES.length);
    // Without usable times: index / fps, as the .glb
    return exportAnimationVrma({ frames: FRAMES.map((f) => ({ ...f, time: 0 })), fps: 10 }).then(readVrma).then((f) => {
      assert.ok(f.times.every((t, i) => close(t, i / 10, 1e-6)));
    });
  });

  test('expressions: the presets through vrmExpressionMap.js (a model with all 13), the custom ones = the AUs', () => {
    const e = file.expressions;
    const value = (name, phase) => e[name][frameOf(phase)];
    for (const name of [...VRM_PRESETS, ...VRMA_CUSTOM_EXPRESSIONS]) assert.equal(value(name, 'neutral'), 0, `${name} at rest`);
    assert.equal(value('blink', 'blink'), 1);
    assert.deepEqual([value('blinkLeft', 'blink'), value('blinkRight', 'blink')], [0, 0], 'both eyes close through blink');
    assert.equal(value('aa', 'jaw'), 1);
    assert.equal(value('happy', 'smile'), 1);
    assert.equal(value('relaxed', 'smile'), 0);
    assert.ok(close(value('ih', 'smile'), 0.5), 'a smile spreads the lips: ih = wide');
    assert.deepEqual([value('blink', 'wink'), value('blinkLeft', 'wink'), value('blinkRight', 'wink')], [0, 1, 0], 'a left wink is blinkLeft');
    assert.ok(close(value('sad', 'wink'), 0.6 * 3 / 4), 'sad = mouthFrown (3 + browDown) / 4');
    assert.equal(value('eyeBlinkLeft', 'blink'), 1);
    assert.equal(value('eyeBlinkRight', 'wink'), 0);
    assert.equal(value('jawOpen', 'jaw'), 1);
    assert.ok(close(value('cheekPuff', 'turn'), 0.5));
    assert.ok(close(value('mouthFrownLeft', 'wink'), 0.6) && close(value('mouthFrownRight', 'wink'), 0.6), 'an unsided AU on both ARKit sides');
    for (const values of Object.values(e)) assert.ok(values.every((v) => v >= 0 && v <= 1), 'weights in 0..1');
  });

  test('the head pose: neck NECK_SHARE and head the rest of the turn, about the same axis (vrmRig.js); mirror reflects it and swaps the sides', async () => {
    for (const mirror of [false, true]) {
      const f = mirror ? await exportAnimationVrma({ frames: FRAMES, fps: FPS, mirror: true }).then(readVrma) : file;
      for (const phase of ['turn', 'wink']) {
        const i = frameOf(phase);
        const q = new THREE.Quaternion().fromArray(FRAMES[i].pose.quaternion);
        const want = mirror ? new THREE.Quaternion(q.x, -q.y, -q.z, q.w) : q;
        const neck = quatAt(f.bones.neck, i), head = quatAt(f.bones.head, i);
        assert.ok(Math.abs(neck.dot(new THREE.Quaternion().slerp(want, NECK_SHARE))) > 1 - 1e-6, `neck ${phase} mirror=${mirror}`);
        assert.ok(Math.abs(head.dot(new THREE.Quaternion().slerp(want, 1 - NECK_SHARE))) > 1 - 1e-6, `head ${phase} mirror=${mirror}`);
        assert.ok(Math.abs(neck.clone().multiply(head).dot(want)) > 1 - 1e-6, 'neck then head = the whole pose');
        // yaw > 0 (the subject turns to their left): the face turns toward the model's own left (+x); mirrored: -x
        const forward = new THREE.Vector3(0, 0, 1).applyQuaternion(neck.clone().multiply(head));
        assert.ok(mirror ? forward.x < -0.2 : forward.x > 0.2, `forward ${forward.toArray()} mirror=${mirror}`);
      }
      const wink = frameOf('wink');
      assert.deepEqual([f.expressions.blinkLeft[wink], f.expressions.blinkRight[wink]], mirror ? [0, 1] : [1, 0], `mirror=${mirror}: the subject's left eye closes the avatar's ${mirror ? 'right' : 'left'}`);
      assert.deepEqual([f.expressions.eyeBlinkLeft[wink], f.expressions.eyeBlinkRight[wink]], mirror ? [0, 1] : [1, 0]);
      for (let i = 1; i < FRAMES.length; i++) assert.ok(quatAt(f.bones.head, i).dot(quatAt(f.bones.head, i - 1)) >= 0, 'keys sign-continuous');
    }
    assert.ok(quatAt(file.bones.head, frameOf('neutral')).angleTo(new THREE.Quaternion()) < 1e-6, 'no pose: the rest');
  });

  test('a face gap holds, then eases to neutral: the same curves as the .glb (faceGaps.js)', async () => {
    const glbDoc = await quietIO().readBinary(await exportAnimationGlb({ frames: FRAMES, fps: FPS }));
    const [anim] = glbDoc.getRoot().listAnimations();
    const weights = anim.listChannels().find((c) => c.getTargetPath() === 'weights');
    const names = weights.getTargetNode().getMesh().listPrimitives()[0].listTargets().map((t) => t.getName());
    const targetCount = weights.getTargetNode().getMesh().listPrimitives()[0].listTargets().length;
    const w = weights.getSampler().getOutput().getArray();
    const glbTimes = weights.getSampler().getInput().getArray();
    assert.deepEqual(Array.from(glbTimes), Array.from(file.times), 'the same key times as the .glb');
    const filled = fillFaceGaps(FRAMES, { fps: FPS });
    const first = PHASE_OF.indexOf('gap'), last = first - 1;
    let held = 0, eased = 0;
    for (let i = first; i < FRAMES.length; i++) {
      const dt = (FRAMES[i].time - FRAMES[last].time) * 1000;
      const vrmaBlink = file.expressions.eyeBlinkLeft[i], glbBlink = w[i * targetCount + names.indexOf('eyeBlinkLeft')];
      assert.ok(close(vrmaBlink, glbBlink), `frame ${i}: eyeBlinkLeft ${vrmaBlink} in the .vrma, ${glbBlink} in the .glb`);
      assert.ok(close(file.expressions.blinkLeft[i], filled.aus[i][at('eyeBlinkLeft')]), 'blinkLeft follows the filled AU');
      const q = quatAt(file.bones.neck, i).multiply(quatAt(file.bones.head, i));
      assert.ok(Math.abs(q.dot(new THREE.Quaternion().fromArray(filled.quaternions[i]))) > 1 - 1e-6, `frame ${i}: the head eases as the filled pose`);
      if (dt <= 250) { held++; assert.equal(vrmaBlink, 1, `frame ${i} (+${dt} ms): held`); }
      else if (dt < 750) { eased++; assert.ok(vrmaBlink > 0 && vrmaBlink < 1 && vrmaBlink <= file.expressions.eyeBlinkLeft[i - 1], `frame ${i} (+${dt} ms): easing (${vrmaBlink})`); }
      else assert.equal(vrmaBlink, 0, `frame ${i} (+${dt} ms): neutral`);
    }
    assert.ok(held >= 5 && eased >= 10, `${held} held, ${eased} easing`);
    assert.ok(quatAt(file.bones.head, FRAMES.length - 1).angleTo(new THREE.Quaternion()) < 1e-6, 'the head back at rest');
  });

  test('expressions: \'presets\' / \'perfectSync\' write one kind; errors are coded; any iterable of frames', async () => {
    const presets = glbJson(await exportAnimationVrma({ frames: FRAMES, expressions: 'presets' })).extensions.VRMC_vrm_animation.expressions;
    assert.deepEqual([Object.keys(presets.preset).length, presets.custom], [13, undefined]);
    const sync = glbJson(await exportAnimationVrma({ frames: FRAMES, expressions: 'perfectSync' })).extensions.VRMC_vrm_animation.expressions;
    assert.deepEqual([sync.preset, Object.keys(sync.custom).length], [undefined, 28]);
    await assert.rejects(exportAnimationVrma({ frames: FRAMES, expressions: 'some' }), (e) => e instanceof AumotionError && e.code === 'BAD_OPTION');
    await assert.rejects(exportAnimationVrma({ frames: [] }), (e) => e instanceof AumotionError && e.code === 'NO_FRAMES');
    await assert.rejects(exportAnimationVrma({ frames: null }), (e) => e instanceof AumotionError && e.code === 'NO_FRAMES');
    const fromIterable = await exportAnimationVrma({ frames: new Set(FRAMES), fps: FPS });
    assert.deepEqual(fromIterable, vrma, 'deterministic, and an iterable is the same as the array');
  });

  test('exportAnimationGlb with a VRM: UNSUPPORTED, pointing to the .vrma', async () => {
    for (const avatar of [TEST_VRM_1, TEST_VRM_0]) {
      await assert.rejects(exportAnimationGlb({ avatar, frames: FRAMES, fps: FPS }), (e) => e instanceof AumotionError && e.code === 'UNSUPPORTED' && /\.vrma/.test(e.message) && /exportAnimationVrma/.test(e.message));
    }
  });

  test('the \'vrma\' download: downloadTake asks the worker for it with mirror, no avatar bytes', async () => {
    assert.ok(DOWNLOAD_FORMATS.includes('vrma'));
    const calls = [];
    const pipeline = { download: async (format, opts) => { calls.push([format, opts]); return new Blob([]); } };
    let asked = 0;
    await downloadTake(/** @type {any} */ (pipeline), 'vrma', { avatar: async () => { asked++; return new Uint8Array(); }, mirror: true });
    assert.deepEqual(calls, [['vrma', { mirror: true }]]);
    assert.equal(asked, 0, 'a .vrma needs no avatar');
  });

  test('the CLI: `aumotion export track.json -o out.vrma` writes the .vrma; --avatar is refused with it; a VRM avatar with -o .glb points to -o .vrma', () => {
    const tmp = mkdtempSync(join(tmpdir(), 'aumotion-vrma-'));
    try {
      writeFileSync(join(tmp, 'track.json'), trackToJson(trackDocument({ file: 'clip.mp4', width: 640, height: 480, fps: FPS }, FRAMES)));
      const cli = (...args) => spawnSync(process.execPath, [join(ROOT, 'bin', 'aumotion.js'), 'export', ...args], { cwd: tmp, encoding: 'utf8' });
      let r = cli('track.json', '-o', 'out.vrma');
      assert.equal(r.status, 0, r.stderr);
      assert.match(r.stderr, new RegExp(`out\\.vrma: VRM Animation, ${FRAMES.length} frames`));
      const out = readFileSync(join(tmp, 'out.vrma'));
      assert.equal(glbJson(out).extensions.VRMC_vrm_animation.specVersion, '1.0');
      return readVrma(out).then((f) => {
        assert.equal(f.times.length, FRAMES.length);
        assert.equal(f.expressions.blink[frameOf('blink')], 1);
        r = cli('track.json', '-o', 'out.vrma', '--mirror');
        assert.equal(r.status, 0, r.stderr);
        r = cli('track.json', '-o', 'out2.vrma', '--avatar', 'x.vrm');
        assert.notEqual(r.status, 0);
        assert.match(r.stderr, /takes no --avatar/);
        assert.ok(!existsSync(join(tmp, 'out2.vrma')));
        writeFileSync(join(tmp, 'me.vrm'), TEST_VRM_1);
        r = cli('track.json', '-o', 'out.glb', '--avatar', 'me.vrm');
        assert.notEqual(r.status, 0);
        assert.match(r.stderr, /-o out\.vrma.*\[UNSUPPORTED\]/s);
      }).finally(() => rmSync(tmp, { recursive: true, force: true }));
    } catch (err) {
      rmSync(tmp, { recursive: true, force: true });
      throw err;
    }
  });
});

// ---------------------------------------------------------------------------------------------
// Headless Chromium: @pixiv/three-vrm-animation plays the .vrma on VRMs loaded by loadAvatar().

const PAGE_IMPORTS = { imports: { ...IMPORT_MAP.imports, '@pixiv/three-vrm-animation': '/node_modules/@pixiv/three-vrm-animation/lib/three-vrm-animation.module.js' } };
const TEST_PAGE = `<!doctype html>
<html><head><meta charset="utf-8"><link rel="icon" href="data:,">
<script type="importmap">${JSON.stringify(PAGE_IMPORTS)}</script>
</head><body>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { VRMAnimationLoaderPlugin, VRMLookAtQuaternionProxy, createVRMAnimationClip } from '@pixiv/three-vrm-animation';
import { loadAvatar } from '/web/src/avatarRig.js';
const fromBase64 = (b64) => Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
async function parseVrma(bytes) {
  const loader = new GLTFLoader();
  loader.register((parser) => new VRMAnimationLoaderPlugin(parser));
  const gltf = await loader.parseAsync(bytes.buffer, '');
  return gltf.userData.vrmAnimations[0];
}
// The raw bone's rotation in the rig root's frame.
function rootQuaternion(rig, node) {
  rig.object3d.updateMatrixWorld(true);
  return rig.object3d.getWorldQuaternion(new THREE.Quaternion()).invert().multiply(node.getWorldQuaternion(new THREE.Quaternion()));
}
window.vrmaTest = {
  /** Plays each .vrma on the model at the given key times; returns per time the expression weights, the morph influences and the raw head rotation, with the rig's head rotation for the same pose. */
  async play({ model, vrmas, times, poses }) {
    const rig = await loadAvatar(new File([fromBase64(model)], 'model.vrm'));
    const vrm = rig.vrm;
    if (vrm.lookAt) { const proxy = new VRMLookAtQuaternionProxy(vrm.lookAt); proxy.name = 'VRMLookAtQuaternionProxy'; vrm.scene.add(proxy); }
    const head = vrm.humanoid.getRawBoneNode('head');
    rig.reset();
    const rest = rootQuaternion(rig, head);
    const out = {};
    for (const [key, { base64, mirror }] of Object.entries(vrmas)) {
      const animation = await parseVrma(fromBase64(base64));
      const clip = createVRMAnimationClip(animation, vrm);
      const mixer = new THREE.AnimationMixer(vrm.scene);
      const action = mixer.clipAction(clip);
      action.play();
      const rows = [];
      for (const [k, t] of times.entries()) {
        mixer.setTime(t);
        vrm.update(0);
        const names = ['blink', 'blinkLeft', 'blinkRight', 'aa', 'happy', 'cheekPuff'];
        const weights = Object.fromEntries(names.map((n) => [n, vrm.expressionManager.getExpression(n)?.weight ?? null]));
        const influence = Math.max(0, ...rig.meshes.flatMap((m) => Array.from(m.morphTargetInfluences)));
        const played = rootQuaternion(rig, head).multiply(rest.clone().invert()).toArray();
        rows.push({ weights, influence, played });
      }
      action.stop();
      mixer.uncacheRoot(vrm.scene);
      // The rig, for the same poses
      rig.mirror = mirror;
      for (const [k, pose] of poses.entries()) {
        if (!pose) continue;
        rig.apply(null, { quaternion: pose, ok: true }, 0);
        rows[k].rig = rootQuaternion(rig, head).multiply(rest.clone().invert()).toArray();
      }
      rig.mirror = false;
      rig.reset();
      out[key] = { rows, tracks: clip.tracks.map((t) => t.name), keys: clip.tracks.map((t) => t.times.length) };
    }
    rig.dispose();
    return { version: rig.vrmVersion, expressions: vrm.expressionManager.expressions.map((e) => e.expressionName), ...out };
  },
};
window.vrmaReady = true;
</script></body></html>`;

const MODELS = [
  { name: 'test VRM 1.0', bytes: TEST_VRM_1, skip: false, custom: true },
  { name: 'test VRM 0.x', bytes: TEST_VRM_0, skip: false, custom: true },
  { name: 'Godette VRM 1.0', path: GODETTE_1.path, skip: GODETTE_1.skip },
  { name: 'Godette VRM 0.x', path: GODETTE_0.path, skip: GODETTE_0.skip },
];

describe('.vrma played by @pixiv/three-vrm-animation in headless Chromium', { skip: SKIP_CHROMIUM }, () => {
  let server, browser, page, vrmas;
  const pageErrors = [];
  before(async () => {
    const [plain, mirrored] = await Promise.all([exportAnimationVrma({ frames: FRAMES, fps: FPS }), exportAnimationVrma({ frames: FRAMES, fps: FPS, mirror: true })]);
    vrmas = { plain: { base64: Buffer.from(plain).toString('base64'), mirror: false }, mirror: { base64: Buffer.from(mirrored).toString('base64'), mirror: true } };
    server = await serveRepo({ '/_vrma/page.html': { body: Buffer.from(TEST_PAGE), type: 'text/html' } });
    browser = await launchChromium();
    page = await browser.newPage();
    page.on('pageerror', (e) => pageErrors.push(e.message));
    page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
    await page.goto(server.url('/_vrma/page.html'));
    await page.waitForFunction(() => window.vrmaReady === true, null, { timeout: 120_000 });
  });
  after(async () => {
    await browser?.close();
    server?.close();
  });

  for (const model of MODELS) {
    test(`${model.name}: blink, aa and happy at their frames; the head turns as the rig turns it (plain and mirrored)`, { skip: model.skip, timeout: 180_000 }, async () => {
      const bytes = model.bytes ?? readFileSync(model.path);
      const times = FRAMES.map((f) => f.time);
      const poses = FRAMES.map((f) => f.pose?.quaternion ?? null);
      const r = await page.evaluate((o) => window.vrmaTest.play(o), { model: Buffer.from(bytes).toString('base64'), vrmas, times, poses });
      const rows = r.plain.rows;
      console.log(`# ${model.name} (VRM ${r.version}): ${r.plain.tracks.length} tracks bound (${r.plain.tracks.filter((t) => t.endsWith('.weight')).length} expressions)`);
      assert.ok(r.plain.keys.every((n) => n === FRAMES.length), 'one key per track frame in every bound track');
      assert.ok(r.plain.tracks.some((t) => t.endsWith('.quaternion')), 'the neck and head tracks bind');
      const w = (phase, name, k = 2) => rows[frameOf(phase, k)].weights[name];
      for (const name of ['blink', 'aa', 'happy']) assert.equal(w('neutral', name), 0, `${name} at rest`);
      assert.ok(close(w('blink', 'blink'), 1), `blink at the blink frames: ${w('blink', 'blink')}`);
      assert.ok(close(w('jaw', 'aa'), 1), `aa at the jaw frames: ${w('jaw', 'aa')}`);
      assert.ok(close(w('smile', 'happy'), 1), `happy at the smile frames: ${w('smile', 'happy')}`);
      assert.equal(w('jaw', 'blink'), 0);
      assert.equal(w('blink', 'aa'), 0);
      assert.ok(close(w('wink', 'blinkLeft'), 1) && w('wink', 'blinkRight') === 0, 'the wink on blinkLeft');
      assert.ok(close(r.mirror.rows[frameOf('wink')].weights.blinkRight, 1) && r.mirror.rows[frameOf('wink')].weights.blinkLeft === 0, 'mirrored: on blinkRight');
      if (model.custom) assert.ok(close(w('turn', 'cheekPuff'), 0.5), 'the ARKit-named custom expression (cheekPuff) plays');
      assert.equal(rows[frameOf('neutral')].influence, 0, 'no morph target moves at rest');
      // (Godette's happy binds its smile targets at 0.5)
      for (const phase of ['blink', 'jaw', 'smile']) assert.ok(rows[frameOf(phase)].influence >= 0.5, `${phase}: a morph target moves (${rows[frameOf(phase)].influence})`);
      // The head: the raw head bone, relative to its rest, as the rig turns it for the same pose.
      for (const key of ['plain', 'mirror']) {
        for (const phase of ['neutral', 'turn', 'wink']) {
          const row = r[key].rows[frameOf(phase)];
          const played = new THREE.Quaternion().fromArray(row.played), rig = new THREE.Quaternion().fromArray(row.rig);
          assert.ok(Math.abs(played.dot(rig)) > 1 - 1e-5, `${key} ${phase}: played ${row.played.map((v) => v.toFixed(4))} vs the rig ${row.rig.map((v) => v.toFixed(4))}`);
        }
        const forward = new THREE.Vector3(0, 0, 1).applyQuaternion(new THREE.Quaternion().fromArray(r[key].rows[frameOf('turn')].played));
        assert.ok(key === 'plain' ? forward.x > 0.2 : forward.x < -0.2, `${key}: yaw +25 turns the face toward the avatar's ${key === 'plain' ? 'own left (+x)' : 'right (-x)'}: ${forward.toArray()}`);
      }
      // The gap: the last frame is back at rest
      assert.ok(new THREE.Quaternion().fromArray(rows[FRAMES.length - 1].played).angleTo(new THREE.Quaternion()) < 1e-4);
      assert.equal(rows[FRAMES.length - 1].weights.blinkLeft, 0);
    });
  }

  test('no page errors', () => {
    assert.deepEqual(pageErrors, []);
  });
});

// ---------------------------------------------------------------------------------------------
// The page: the .vrma download for a VRM avatar.

describe('the page offers .vrma for a VRM avatar (production build, headless Chromium)', { skip: SKIP_CHROMIUM || SKIP_FFMPEG, timeout: 600_000 }, () => {
  let tmp, server, browser, page;
  const pageErrors = [];
  before(async () => {
    tmp = mkdtempSync(join(tmpdir(), 'aumotion-vrma-page-'));
    const { build } = await import('vite');
    await build({ configFile: join(ROOT, 'web', 'vite.config.js'), logLevel: 'error', build: { outDir: join(tmp, 'site'), emptyOutDir: true } });
    ffmpeg(['-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', '640x480', '-r', '10', '-i', 'pipe:0', '-pix_fmt', 'yuv420p', join(tmp, 'face.mp4')], Buffer.concat(faceFrames(10)));
    writeFileSync(join(tmp, 'me.vrm'), TEST_VRM_0);
    server = await serveRepo({}, { root: join(tmp, 'site') });
    browser = await launchChromium();
    page = await browser.newPage({ acceptDownloads: true });
    page.on('pageerror', (e) => pageErrors.push(e.message));
    await page.goto(server.url('/'));
    await page.waitForFunction(() => /^Ready|failed/.test(document.getElementById('status').textContent), null, { timeout: 120_000 });
  });
  after(async () => {
    await browser?.close();
    server?.close();
    if (tmp) rmSync(tmp, { recursive: true, force: true });
  });

  test('a VRM picked: .vrma instead of .glb; it downloads the video\'s animation; the default avatar brings .glb back', async () => {
    const shown = () => page.evaluate(() => Object.fromEntries(['dl-glb', 'dl-glb-meshopt', 'dl-vrma', 'dl-json'].map((id) => [id, !document.getElementById(id).hidden])));
    assert.deepEqual(await shown(), { 'dl-glb': true, 'dl-glb-meshopt': true, 'dl-vrma': false, 'dl-json': true }, 'the default avatar: .glb');
    await page.setInputFiles('#video-file', join(tmp, 'face.mp4'));
    await page.waitForSelector('#result:not([hidden])', { timeout: 300_000 });
    await page.setInputFiles('#avatar-file', join(tmp, 'me.vrm'));
    await page.waitForFunction(() => document.getElementById('avatar').rig?.vrm && !document.getElementById('dl-vrma').hidden, null, { timeout: 60_000 });
    assert.deepEqual(await shown(), { 'dl-glb': false, 'dl-glb-meshopt': false, 'dl-vrma': true, 'dl-json': true }, 'a VRM: .vrma');
    const [download] = await Promise.all([page.waitForEvent('download'), page.click('#dl-vrma')]);
    assert.equal(download.suggestedFilename(), 'aumotion.vrma');
    const bytes = readFileSync(await download.path());
    assert.equal((await validateGlb(bytes)).issues.numErrors, 0);
    const f = await readVrma(bytes);
    assert.equal(f.times.length, 10, 'one key per video frame');
    assert.equal(f.ext.specVersion, '1.0');
    assert.equal(await page.textContent('#error'), '');
    await page.selectOption('#avatar-pick', 'default');
    await page.waitForFunction(() => !document.getElementById('avatar').rig?.vrm && !document.getElementById('dl-glb').hidden, null, { timeout: 60_000 });
    assert.deepEqual(await shown(), { 'dl-glb': true, 'dl-glb-meshopt': true, 'dl-vrma': false, 'dl-json': true });
    assert.deepEqual(pageErrors, []);
  });
});
