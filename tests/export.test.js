// The glTF animation exporter (web/src/animationExporter.js), face gaps (web/src/faceGaps.js), the
// CSV table (web/src/trackExport.js) and `aumotion export`.
//
// Node, no tools: gap filling, CSV shape, and the exporter on a hand-made avatar (a rotated parent
// chain, two morph meshes, a head whose origin is outside its mesh) checked key by key, plus the
// default avatar (meshopt) staying compressed. With ffmpeg: `aumotion export` on a synthetic clip
// (a sample photo moved around, with a no-face gap); with ../shared: a real clip and a third-party
// avatar. In headless Chromium (tests/browser/export-playback.html): three's GLTFLoader plays the
// exported clip and its morph influences and head rotation are the exported ones, and the same as
// the rig (avatarRig.js) gives on the original avatar; the exporter itself runs in the page too.
import { test, describe, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import * as THREE from 'three';
import { Document, MathUtils, WebIO } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { ROOT, SHARED, SKIP_FFMPEG, SKIP_SHARED, writeFaceClip } from './helpers/fixtures.js';
import { IMPORT_MAP, SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';
import { glbJson, validateGlb } from './helpers/gltf.js';
import { AU_NAMES } from '../web/src/auNames.js';
import { SKIP_BLENDER, blenderReport } from './helpers/blender.js';
import { GAP_EASE_MS, GAP_HOLD_MS, FaceGapFiller, fillFaceGaps, gapWeight } from '../web/src/faceGaps.js';
import { CSV_HEADER, trackToCsv } from '../web/src/trackExport.js';
import { exportAnimationGlb, inspectAvatar, readAvatar } from '../web/src/animationExporter.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { signContinuous } from '../web/src/gltfAnimation.js';

const CLI = join(ROOT, 'bin', 'aumotion.js');
const DEFAULT_AVATAR = join(ROOT, 'public', 'avatars', 'aumotion-head.glb');
const run = (...args) => spawnSync(process.execPath, [CLI, ...args], { encoding: 'utf8', maxBuffer: 1 << 26 });
const au = (id) => AU_NAMES.indexOf(id);
const DEG = Math.PI / 180;

/** [x, y, z, w] of the README's pose convention: Euler(-pitch, yaw, roll, 'YXZ'), degrees. */
const poseQ = (yaw, pitch, roll = 0) => new THREE.Quaternion().setFromEuler(new THREE.Euler(-pitch * DEG, yaw * DEG, roll * DEG, 'YXZ')).toArray();

/** A track document: AUs and pose vary per frame; `gap` frame indices have no face; `noPose` a face but no pose. */
function syntheticTrack(n, fps, { gap = [], noPose = [] } = {}) {
  const frames = [];
  for (let i = 0; i < n; i++) {
    const time = Math.round((i / fps) * 1e4) / 1e4;
    if (gap.includes(i)) {
      frames.push({ index: i, time, face: false, confidence: 0, box: null, landmarks: null, pose: null, aus: null });
      continue;
    }
    const aus = AU_NAMES.map((_, k) => Math.round((0.5 + 0.45 * Math.sin(i / 3 + k)) * 1000) / 1000);
    const yaw = 25 * Math.sin(i / 5), pitch = 10 * Math.cos(i / 7), roll = 5 * Math.sin(i / 4);
    const pose = noPose.includes(i) ? null : { quaternion: poseQ(yaw, pitch, roll), yawPitchRoll: [yaw, pitch, roll], translation: [0, 0, 500] };
    frames.push({ index: i, time, face: true, confidence: 1, box: [0, 0, 1, 1], landmarks: [], pose, aus });
  }
  return { schema: 1, source: { file: 'synthetic', width: 640, height: 480, fps, frames: n }, auNames: AU_NAMES, summary: { framesWithFace: n - gap.length }, frames };
}

const axisAngle = (x, y, z, deg) => new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(x, y, z).normalize(), deg * DEG).toArray();

function triangle(doc, name, center, targets) {
  const buffer = doc.getRoot().listBuffers()[0];
  const [cx, cy, cz] = center;
  const pos = doc.createAccessor().setType('VEC3').setBuffer(buffer)
    .setArray(new Float32Array([cx - 0.05, cy, cz, cx + 0.05, cy, cz, cx, cy + 0.1, cz + 0.02]));
  const prim = doc.createPrimitive().setAttribute('POSITION', pos);
  for (const target of targets) {
    const d = doc.createAccessor().setType('VEC3').setBuffer(buffer).setArray(new Float32Array([0, 0, 0.01, 0, 0, 0, 0, -0.01, 0]));
    prim.addTarget(doc.createPrimitiveTarget(target).setAttribute('POSITION', d)); // written as mesh.extras.targetNames
  }
  return doc.createMesh(name).addPrimitive(prim).setWeights(targets.map(() => 0));
}

const FACE_TARGETS = ['jawOpen', 'eyeBlink_L', 'eyeBlink_R', 'mouthUpperUpLeft', 'mouthUpperUpRight', 'unrelatedShape'];

/**
 * A hand-made avatar: Body (turned, moved, scaled) > Neck (tilted) > Head (own rest rotation; mesh
 * `Face`) > Teeth (mesh with jawOpen) and HeadTop_End (a tip, never the head). `originOutside`
 * moves the head's mesh 0.5 up from the Head origin (a head exported with its origin at the feet).
 */
async function syntheticAvatar({ originOutside = false } = {}) {
  const doc = new Document();
  doc.createBuffer();
  const up = originOutside ? 0.5 : 0;
  const head = doc.createNode('Head').setTranslation([0, 0.1, 0.02]).setRotation(axisAngle(0, 0, 1, 10)).setMesh(triangle(doc, 'Face', [0, up, 0], FACE_TARGETS));
  head.addChild(doc.createNode('Teeth').setTranslation([0, up + 0.02, 0.01]).setMesh(triangle(doc, 'TeethMesh', [0, 0, 0], ['jawOpen'])));
  head.addChild(doc.createNode('HeadTop_End').setTranslation([0, up + 0.2, 0]));
  const neck = doc.createNode('Neck').setTranslation([0, 0.3, 0]).setRotation(axisAngle(1, 0, 0, 20)).addChild(head);
  const body = doc.createNode('Body').setTranslation([0, 1, 0]).setRotation(axisAngle(0, 1, 0, 30)).setScale([2, 2, 2]).addChild(neck);
  doc.createScene('scene').addChild(body);
  doc.getRoot().setDefaultScene(doc.getRoot().listScenes()[0]);
  return new WebIO().writeBinary(doc);
}

/** The exported document's animation, channel by target node name and path. */
async function channels(glb) {
  const doc = await readAvatar(glb);
  const anims = doc.getRoot().listAnimations();
  const byKey = {};
  for (const c of anims[0]?.listChannels() ?? []) byKey[`${c.getTargetNode().getName()}.${c.getTargetPath()}`] = c.getSampler();
  return { doc, anims, byKey };
}

const qAngle = (a, b) => 2 * Math.acos(Math.min(1, Math.abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]))) / DEG;
const qmul = (a, b) => new THREE.Quaternion().fromArray(a).multiply(new THREE.Quaternion().fromArray(b)).toArray();

/** World rotation and world position of `point` (Head's local coordinates) with Head's TRS set to a key. */
function headWorld(doc, { rotation, translation }, point = [0, 0, 0]) {
  const head = doc.getRoot().listNodes().find((n) => n.getName() === 'Head');
  const rest = { r: head.getRotation(), t: head.getTranslation() };
  head.setRotation(rotation);
  if (translation) head.setTranslation(translation);
  const m = head.getWorldMatrix();
  const t = [0, 0, 0], r = [0, 0, 0, 1], s = [1, 1, 1];
  MathUtils.decompose(m, t, r, s);
  const p = new THREE.Vector3(...point).applyMatrix4(new THREE.Matrix4().fromArray(m)).toArray();
  head.setRotation(rest.r).setTranslation(rest.t);
  return { r, p };
}

// ---------------------------------------------------------------------------------------------
describe('face gaps', () => {
  test('hold, then smoothstep back to neutral; leading no-face frames are neutral', () => {
    const fps = 20, q30 = poseQ(30, 0);
    const frames = Array.from({ length: 32 }, (_, i) => {
      const face = i >= 2 && i <= 5;
      return { index: i, time: i / fps, face, aus: face ? AU_NAMES.map(() => 0.8) : null, pose: face ? { quaternion: q30 } : null };
    });
    const { times, aus, quaternions, noFace } = fillFaceGaps(frames, { fps });
    assert.deepEqual(noFace, frames.map((f) => !f.face));
    assert.equal(times[7], (7 * 1000) / fps, 'times in ms');
    for (const i of [0, 1]) {
      assert.ok(aus[i].every((v) => v === 0));
      assert.deepEqual(Array.from(quaternions[i]), [0, 0, 0, 1]);
    }
    // Last face at t = 0.25 s. Hold until 0.25 s later, half way at hold + ease/2, neutral after hold + ease.
    const at = (elapsedMs) => 5 + Math.round((elapsedMs / 1000) * fps);
    assert.ok(Math.abs(aus[at(100)][0] - 0.8) < 1e-6);
    assert.ok(Math.abs(aus[at(GAP_HOLD_MS)][0] - 0.8) < 1e-6);
    assert.ok(qAngle(quaternions[at(GAP_HOLD_MS)], q30) < 0.1); // degrees (float32 keys)
    const mid = at(GAP_HOLD_MS + GAP_EASE_MS / 2);
    assert.ok(Math.abs(aus[mid][0] - 0.4) < 1e-6, `${aus[mid][0]}`);
    assert.ok(Math.abs(qAngle(quaternions[mid], [0, 0, 0, 1]) - 15) < 0.1);
    assert.ok(aus[at(GAP_HOLD_MS + GAP_EASE_MS)].every((v) => v === 0));
    assert.deepEqual(Array.from(quaternions[31]), [0, 0, 0, 1]);
    // Monotonic ease.
    for (let i = 6; i < 31; i++) assert.ok(aus[i + 1][0] <= aus[i][0] + 1e-9);
    assert.equal(gapWeight(0), 1);
    assert.equal(gapWeight(10_000), 0);
    assert.equal(gapWeight(GAP_HOLD_MS), 1);
    assert.ok(Math.abs(gapWeight(GAP_HOLD_MS + GAP_EASE_MS / 2) - 0.5) < 1e-12);
    // The live filler gives the same curve one frame at a time (times in ms).
    const live = new FaceGapFiller();
    frames.forEach((f, i) => {
      const out = live.next(f.time * 1000, f.face ? f.aus : null, f.face ? f.pose.quaternion : null);
      assert.ok(Math.abs(out.aus[0] - aus[i][0]) < 1e-6, `live frame ${i}`);
    });
  });

  test('a face without a pose keeps its AUs and eases only the rotation; mirror swaps sides', () => {
    const doc = syntheticTrack(20, 30, { noPose: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19] });
    const g = fillFaceGaps(doc.frames, { fps: 30 });
    assert.deepEqual(Array.from(g.aus[15]), Array.from(Float32Array.from(doc.frames[15].aus)));
    assert.ok(qAngle(g.quaternions[12], doc.frames[9].pose.quaternion) < 0.1); // 0.1 s later: held
    assert.ok(qAngle(g.quaternions[19], [0, 0, 0, 1]) < qAngle(doc.frames[9].pose.quaternion, [0, 0, 0, 1])); // 0.33 s: easing
    const m = fillFaceGaps(doc.frames, { fps: 30, mirror: true });
    assert.equal(m.aus[3][au('eyeBlinkLeft')], g.aus[3][au('eyeBlinkRight')]);
    assert.equal(m.aus[3][au('jawOpen')], g.aus[3][au('jawOpen')]);
    const [x, y, z, w] = g.quaternions[3];
    assert.ok(qAngle(m.quaternions[3], [x, -y, -z, w]) < 0.1);
  });

  test('frame times fall back to index / fps when missing or not increasing', () => {
    const frames = [0, 0, 0].map((t, i) => ({ index: i, time: t, face: false }));
    assert.deepEqual(Array.from(fillFaceGaps(frames, { fps: 10 }).times), [0, 100, 200]);
  });
});

// ---------------------------------------------------------------------------------------------
test('quaternion keys are made sign-continuous (q and -q are one rotation; LINEAR keys must not swing the long way)', () => {
  const h = Math.SQRT1_2;
  const keys = Float32Array.from([0, 0, 0, 1, 0, -h, 0, -h, 0, 0.8, 0, 0.6, 0, 0, 0, -1]);
  signContinuous(keys);
  const key = (i) => Array.from(keys.slice(i * 4, i * 4 + 4), (v) => v + 0); // -0 -> 0
  assert.deepEqual(key(1), [0, h, 0, h].map(Math.fround)); // flipped toward the first
  assert.deepEqual(key(2), [0, 0.8, 0, 0.6].map(Math.fround)); // already on that side
  assert.deepEqual(key(3), [0, 0, 0, 1]); // flipped back: its dot with (0, .8, 0, .6) was < 0
});

test('CSV: header, one row per frame, empty cells without a face, fixed decimals', () => {
  const doc = syntheticTrack(6, 30, { gap: [2], noPose: [4] });
  doc.frames[0].aus[0] = 0.1; doc.frames[0].pose.yawPitchRoll = [-0.001, 12.3456, -7];
  const lines = trackToCsv(doc).split('\n');
  assert.equal(lines.pop(), '');
  assert.equal(lines[0], ['index', 'time_s', 'face', ...AU_NAMES, 'yaw', 'pitch', 'roll'].join(','));
  assert.equal(CSV_HEADER.length, 30);
  assert.equal(lines.length, 7);
  const rows = lines.slice(1).map((l) => l.split(','));
  assert.ok(rows.every((r) => r.length === 30));
  assert.deepEqual(rows[0].slice(0, 4), ['0', '0.0000', '1', '0.100']);
  assert.deepEqual(rows[0].slice(27), ['0.00', '12.35', '-7.00']);
  assert.deepEqual(rows[2].slice(0, 3), ['2', '0.0667', '0']);
  assert.ok(rows[2].slice(3).every((c) => c === ''));
  assert.ok(rows[4].slice(3, 27).every((c) => /^\d\.\d{3}$/.test(c)));
  assert.deepEqual(rows[4].slice(27), ['', '', '']);
});

// ---------------------------------------------------------------------------------------------
describe('exporter', () => {
  test('hand-made avatar: one key per frame, weights per target, head rotation in the root frame', async () => {
    const n = 40, fps = 25;
    const track = syntheticTrack(n, fps, { gap: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35] });
    const avatar = await syntheticAvatar();
    const glb = await exportAnimationGlb({ avatar, frames: track.frames, fps });
    const report = await validateGlb(glb);
    assert.equal(report.issues.numErrors, 0, JSON.stringify(report.issues.messages.slice(0, 5)));
    assert.equal(report.issues.numWarnings, 0, JSON.stringify(report.issues.messages.slice(0, 5)));
    const { doc, anims, byKey } = await channels(glb);
    assert.equal(anims.length, 1);
    assert.equal(anims[0].getName(), 'aumotion');
    assert.deepEqual(Object.keys(byKey).sort(), ['Head.rotation', 'Head.weights', 'Teeth.weights']); // node names
    const times = byKey['Head.rotation'].getInput().getArray();
    assert.equal(times.length, n);
    track.frames.forEach((f, i) => assert.ok(Math.abs(times[i] - f.time) < 1e-6));
    const face = byKey['Head.weights'].getOutput().getArray(), T = FACE_TARGETS.length;
    assert.equal(face.length, n * T);
    assert.equal(byKey['Teeth.weights'].getOutput().getArray().length, n);
    const filled = fillFaceGaps(track.frames, { fps });
    const close = (a, b) => Math.abs(a - b) < 1e-6;
    for (let i = 0; i < n; i++) {
      const a = filled.aus[i];
      assert.ok(close(face[i * T + 0], a[au('jawOpen')]));
      assert.ok(close(face[i * T + 1], a[au('eyeBlinkLeft')]));
      assert.ok(close(face[i * T + 2], a[au('eyeBlinkRight')]));
      assert.ok(close(face[i * T + 3], a[au('mouthUpperUp')]) && close(face[i * T + 4], a[au('mouthUpperUp')]));
      assert.equal(face[i * T + 5], 0);
      assert.ok(close(byKey['Teeth.weights'].getOutput().getArray()[i], a[au('jawOpen')]));
    }
    assert.ok(face[30 * T] > 0 && face[30 * T] < face[19 * T], 'easing in the gap');
    assert.equal(face[39 * T + 1], Math.fround(track.frames[39].aus[au('eyeBlinkLeft')]));
    // World rotation of the head = pose rotation x rest world rotation; the head origin stays put.
    const rot = byKey['Head.rotation'].getOutput().getArray();
    const rest = headWorld(doc, { rotation: doc.getRoot().listNodes().find((x) => x.getName() === 'Head').getRotation() });
    for (let i = 0; i < n; i++) {
      const w = headWorld(doc, { rotation: Array.from(rot.subarray(4 * i, 4 * i + 4)) });
      assert.ok(qAngle(w.r, qmul(Array.from(filled.quaternions[i]), rest.r)) < 0.1, `frame ${i}: ${qAngle(w.r, qmul(Array.from(filled.quaternions[i]), rest.r))}°`);
      if (i) assert.ok(rot.subarray(4 * i, 4 * i + 4).reduce((s, v, k) => s + v * rot[4 * (i - 1) + k], 0) > 0, 'sign-continuous keys');
    }
    assert.ok(qAngle(filled.quaternions[5], [0, 0, 0, 1]) > 5, 'the pose moves');
  });

  test('head origin outside its mesh: rotation about the estimated neck, with a translation channel', async () => {
    const track = syntheticTrack(12, 30);
    const glb = await exportAnimationGlb({ avatar: await syntheticAvatar({ originOutside: true }), frames: track.frames, fps: 30 });
    assert.equal((await validateGlb(glb)).issues.numErrors, 0);
    const { doc, byKey } = await channels(glb);
    const info = await inspectAvatar(await syntheticAvatar({ originOutside: true }));
    assert.deepEqual(info.head, ['Head']);
    const tr = byKey['Head.translation'].getOutput().getArray(), rot = byKey['Head.rotation'].getOutput().getArray();
    assert.equal(tr.length, 12 * 3);
    // The pivot (root frame) is the same point in every key.
    const head = doc.getRoot().listNodes().find((x) => x.getName() === 'Head');
    const inv = new THREE.Matrix4().fromArray(head.getWorldMatrix()).invert();
    const pivotLocal = new THREE.Vector3(...info.pivot).applyMatrix4(inv).toArray();
    for (let i = 0; i < 12; i++) {
      const w = headWorld(doc, { rotation: Array.from(rot.subarray(4 * i, 4 * i + 4)), translation: Array.from(tr.subarray(3 * i, 3 * i + 3)) }, pivotLocal);
      assert.ok(w.p.every((v, k) => Math.abs(v - info.pivot[k]) < 1e-5), `frame ${i}: ${w.p} vs ${info.pivot}`);
    }
    assert.ok(info.pivot[1] > head.getWorldTranslation()[1] + 0.5, 'pivot up at the mesh, not at the node origin');
  });

  test('mirror swaps Left and Right targets and reflects the rotation', async () => {
    const track = syntheticTrack(6, 30);
    const avatar = await syntheticAvatar();
    const plain = (await channels(await exportAnimationGlb({ avatar, frames: track.frames, fps: 30 }))).byKey;
    const { doc, byKey: mirrored } = await channels(await exportAnimationGlb({ avatar, frames: track.frames, fps: 30, mirror: true }));
    const a = plain['Head.weights'].getOutput().getArray(), b = mirrored['Head.weights'].getOutput().getArray();
    assert.equal(b[1], a[2]);
    assert.equal(b[2], a[1]);
    assert.equal(b[0], a[0]);
    const rest = headWorld(doc, { rotation: doc.getRoot().listNodes().find((x) => x.getName() === 'Head').getRotation() }).r;
    const rot = mirrored['Head.rotation'].getOutput().getArray();
    for (let i = 0; i < 6; i++) {
      const [x, y, z, w] = track.frames[i].pose.quaternion;
      const got = headWorld(doc, { rotation: Array.from(rot.subarray(4 * i, 4 * i + 4)) }).r;
      assert.ok(qAngle(got, qmul([x, -y, -z, w], rest)) < 0.1, `frame ${i}`);
    }
  });

  test('the default export is core glTF: no required extension, valid, sparse targets keep it small', async (t) => {
    assert.ok(existsSync(DEFAULT_AVATAR), 'public/avatars/aumotion-head.glb is part of the package');
    const track = syntheticTrack(30, 30, { gap: [10, 11, 12] });
    const t0 = performance.now();
    const glb = await exportAnimationGlb({ frames: track.frames, fps: 30 }); // default avatar, default packing
    const ms = performance.now() - t0;
    const report = await validateGlb(glb);
    assert.equal(report.issues.numErrors, 0, JSON.stringify(report.issues.messages.slice(0, 5)));
    const json = glbJson(glb);
    const inputJson = glbJson(readFileSync(DEFAULT_AVATAR));
    assert.ok(inputJson.extensionsRequired?.includes('EXT_meshopt_compression'), 'the default avatar is meshopt-compressed');
    assert.deepEqual(json.extensionsRequired ?? [], [], 'Blender, assimp and UniVRM read no required extension');
    for (const mesh of json.meshes) for (const p of mesh.primitives) {
      assert.equal(json.accessors[p.attributes.POSITION].componentType, 5126, 'float positions (core glTF)');
      for (const tgt of p.targets ?? []) {
        const a = json.accessors[tgt.POSITION];
        if (a.max.some((v) => v !== 0) || a.min.some((v) => v !== 0)) assert.ok(a.sparse, 'a morph target that moves anything is sparse');
      }
    }
    const inSize = readFileSync(DEFAULT_AVATAR).length;
    assert.ok(glb.length < 4_000_000, `plain output ${glb.length} B for a ${inSize} B meshopt avatar`);
    assert.equal(json.animations.length, 1);
    for (const ch of json.animations[0].channels) assert.equal(json.accessors[json.animations[0].samplers[ch.sampler].input].count, 30);
    t.diagnostic(`default avatar: ${inSize} B (meshopt) -> ${glb.length} B plain, ${ms.toFixed(0)} ms`);
  });

  test("compress: 'meshopt' on request: the default avatar stays compressed, a plain avatar gets compressed", async (t) => {
    const track = syntheticTrack(30, 30);
    const glb = await exportAnimationGlb({ frames: track.frames, fps: 30, compress: 'meshopt' });
    assert.equal((await validateGlb(glb)).issues.numErrors, 0);
    assert.ok(glbJson(glb).extensionsRequired.includes('EXT_meshopt_compression'));
    const inSize = readFileSync(DEFAULT_AVATAR).length;
    assert.ok(glb.length < inSize * 1.5 + 200_000, `output ${glb.length} B for a ${inSize} B avatar`);
    const plainAvatar = await exportAnimationGlb({ frames: track.frames, fps: 30 });
    const again = await exportAnimationGlb({ avatar: plainAvatar, frames: track.frames, fps: 30, compress: 'meshopt' });
    assert.equal((await validateGlb(again)).issues.numErrors, 0);
    assert.ok(glbJson(again).extensionsRequired.includes('EXT_meshopt_compression'));
    assert.ok(again.length < plainAvatar.length, `meshopt ${again.length} B < plain ${plainAvatar.length} B`);
    await assert.rejects(exportAnimationGlb({ frames: track.frames, compress: 'zip' }), { code: 'BAD_OPTION' });
    t.diagnostic(`meshopt: default avatar ${glb.length} B; a plain avatar ${plainAvatar.length} -> ${again.length} B`);
  });

  test('errors: not glTF, no morph targets, no frames', async () => {
    const frames = syntheticTrack(2, 30).frames;
    // The avatar binding's errors (avatarBinding.js), as the rig gives them.
    const fails = (code, message) => (e) => {
      assert.ok(e instanceof AumotionError, `expected an AumotionError, got ${e}`);
      assert.equal(e.code, code, e.message);
      assert.match(e.message, message);
      return true;
    };
    await assert.rejects(exportAnimationGlb({ avatar: new TextEncoder().encode('hello'), frames }),
      fails('NOT_GLTF', /^The avatar file is not a glTF 3D model \(\.glb or \.gltf\)\. Export the avatar as glTF 2\.0/));
    const doc = new Document();
    doc.createBuffer();
    doc.createScene().addChild(doc.createNode('Head').setMesh(triangle(doc, 'm', [0, 0, 0], [])));
    await assert.rejects(exportAnimationGlb({ avatar: await new WebIO().writeBinary(doc), frames }),
      fails('NO_MORPH_TARGETS', /^The avatar file has no morph targets \(blend shapes\), so its face cannot move\./));
    const named = new Document();
    named.createBuffer();
    named.createScene().addChild(named.createNode('Head').setMesh(triangle(named, 'm', [0, 0, 0], ['smile', 'blink_both'])));
    await assert.rejects(exportAnimationGlb({ avatar: await new WebIO().writeBinary(named), frames }),
      fails('NO_MORPH_TARGETS', /^None of the avatar's 2 morph targets \("smile", "blink_both"\) is one aumotion can drive\. It looked for ARKit/));
    const empty = new Document();
    empty.createBuffer();
    empty.createScene().addChild(empty.createNode('Head'));
    await assert.rejects(exportAnimationGlb({ avatar: await new WebIO().writeBinary(empty), frames }), fails('NO_MESH', /^The avatar file has no mesh: there is nothing to show\.$/));
    const avatar = await syntheticAvatar();
    const truncated = avatar.slice(0, 100);
    await assert.rejects(exportAnimationGlb({ avatar: truncated, frames }),
      fails('PARSE', new RegExp(`^The avatar file is a truncated GLB file: its header says ${avatar.length} bytes, but the file has only 100\\.`)));
    await assert.rejects(exportAnimationGlb({ avatar, frames: [] }), fails('NO_FRAMES', /^no frames to export$/));
  });
});

// ---------------------------------------------------------------------------------------------
describe('aumotion export', () => {
  let dir;
  before(() => { dir = mkdtempSync(join(tmpdir(), 'aumotion-export-')); });
  after(() => rmSync(dir, { recursive: true, force: true }));

  /** Checks a written .glb: valid, every channel `keys` keys, weights = keys x targets. */
  function checkGlb(path, keys) {
    const bytes = readFileSync(path);
    const json = glbJson(bytes);
    assert.equal(json.animations.length, 1);
    const anim = json.animations[0];
    let weights = 0;
    for (const ch of anim.channels) {
      const s = anim.samplers[ch.sampler];
      assert.equal(json.accessors[s.input].count, keys, 'one key per video frame');
      const out = json.accessors[s.output].count;
      if (ch.target.path === 'weights') {
        weights++;
        const targets = json.meshes[json.nodes[ch.target.node].mesh].primitives[0].targets.length;
        assert.equal(out, keys * targets);
      } else assert.equal(out, keys);
    }
    assert.ok(weights >= 1);
    assert.ok(anim.channels.some((c) => c.target.path === 'rotation'));
    return validateGlb(bytes).then((r) => assert.equal(r.issues.numErrors, 0, JSON.stringify(r.issues.messages.slice(0, 5))));
  }

  test('--compress: plain by default, meshopt on request, anything else is a usage error', async () => {
    const trackPath = join(dir, 'compress.json');
    writeFileSync(trackPath, JSON.stringify(syntheticTrack(6, 30)));
    const plain = join(dir, 'plain-out.glb'), small = join(dir, 'meshopt-out.glb');
    assert.equal(run('export', trackPath, '-o', plain).status, 0);
    assert.equal(run('export', trackPath, '-o', small, '--compress', 'meshopt').status, 0);
    await checkGlb(plain, 6);
    await checkGlb(small, 6);
    assert.deepEqual(glbJson(readFileSync(plain)).extensionsRequired ?? [], []);
    assert.ok(glbJson(readFileSync(small)).extensionsRequired.includes('EXT_meshopt_compression'));
    const r = run('export', trackPath, '-o', join(dir, 'x.glb'), '--compress', 'zip');
    assert.equal(r.status, 2);
    assert.match(r.stderr, /--compress takes none or meshopt/);
  });

  test('bad avatar or input: exit 1 with a message, no output file; usage: exit 2', async () => {
    const trackPath = join(dir, 'track.json');
    writeFileSync(trackPath, JSON.stringify(syntheticTrack(5, 30)));
    const notGltf = join(dir, 'notes.glb');
    writeFileSync(notGltf, 'this is not a glb');
    const out = join(dir, 'bad.glb');
    let r = run('export', trackPath, '-o', out, '--avatar', notGltf);
    assert.equal(r.status, 1);
    assert.match(r.stderr.trim(), /^aumotion: .*notes\.glb: The avatar "notes\.glb" is not a glTF 3D model \(\.glb or \.gltf\)\. .+ \[NOT_GLTF\]$/);
    assert.ok(!existsSync(out));
    const doc = new Document();
    doc.createBuffer();
    doc.createScene().addChild(doc.createNode('Head').setMesh(triangle(doc, 'm', [0, 0, 0], ['smile'])));
    const plain = join(dir, 'plain.glb');
    writeFileSync(plain, await new WebIO().writeBinary(doc));
    r = run('export', trackPath, '-o', out, '--avatar', plain);
    assert.equal(r.status, 1);
    assert.match(r.stderr.trim(), /^aumotion: .*plain\.glb: None of the avatar's 1 morph targets \("smile"\) is one aumotion can drive\. .+ \[NO_MORPH_TARGETS\]$/);
    assert.ok(!existsSync(out));
    const fake = join(dir, 'fake.mp4');
    writeFileSync(fake, 'text');
    r = run('export', fake, '-o', out);
    assert.equal(r.status, 1);
    assert.match(r.stderr, /fake\.mp4: |needs ffmpeg|ffmpeg and ffprobe are needed/);
    assert.ok(!existsSync(out));
    assert.deepEqual(readFileSync(dir + '/track.json', 'utf8').length > 0, true);
    assert.equal(run('export', trackPath).status, 2);
    assert.equal(run('export', '--help').status, 0);
    // A track JSON exports without ffmpeg.
    r = run('export', trackPath, '-o', join(dir, 'fromjson.glb'));
    assert.equal(r.status, 0, r.stderr);
    await checkGlb(join(dir, 'fromjson.glb'), 5);
  });

  test('fresh clone: a synthetic clip with a no-face gap, default and hand-made avatars', { skip: SKIP_FFMPEG }, async () => {
    const N = 20;
    const clip = join(dir, 'synthetic.mp4');
    writeFaceClip(clip, { n: N, gap: [12, 13, 14] }); // frames 12..14: no face
    const probe = spawnSync('ffprobe', ['-v', 'error', '-select_streams', 'v:0', '-count_frames', '-show_entries', 'stream=nb_read_frames', '-of', 'csv=p=0', clip], { encoding: 'utf8' });
    const count = Number(probe.stdout.trim());
    assert.equal(count, N);
    const out = join(dir, 'synthetic.glb');
    let r = run('export', clip, '-o', out);
    assert.equal(r.status, 0, r.stderr);
    assert.match(r.stderr, new RegExp(`${N} frames \\((\\d+) with a face\\)`));
    const faces = Number(/\((\d+) with a face\)/.exec(r.stderr)[1]);
    assert.ok(faces >= N - 5 && faces <= N - 3, `${faces} frames with a face`);
    await checkGlb(out, count);
    const own = join(dir, 'own.glb');
    writeFileSync(own, await syntheticAvatar());
    r = run('export', clip, '-o', join(dir, 'own-out.glb'), '--avatar', own, '--mirror');
    assert.equal(r.status, 0, r.stderr);
    await checkGlb(join(dir, 'own-out.glb'), count);
  });

  test('a real clip and a third-party avatar (../shared)', { skip: SKIP_SHARED || SKIP_FFMPEG }, async (t) => {
    const clip = join(SHARED, 'videos', 'pyfeat_testdata--single_face.mp4');
    const avatar = join(SHARED, 'avatars', 'makehuman-head', 'mh_head_arkit.glb');
    const probe = spawnSync('ffprobe', ['-v', 'error', '-select_streams', 'v:0', '-count_frames', '-show_entries', 'stream=nb_read_frames', '-of', 'csv=p=0', clip], { encoding: 'utf8' });
    const count = Number(probe.stdout.trim());
    assert.equal(count, 72);
    const out = join(dir, 'single_face.glb');
    const t0 = performance.now();
    const r = run('export', clip, '-o', out, '--avatar', avatar);
    const ms = performance.now() - t0;
    assert.equal(r.status, 0, r.stderr);
    await checkGlb(out, count);
    const json = glbJson(readFileSync(out));
    assert.ok(json.animations[0].channels.some((c) => c.target.path === 'translation'), 'makehuman: origin at the feet, so the head turns about the neck');
    t.diagnostic(`single_face.mp4 (${count} frames) + makehuman head: ${ms.toFixed(0)} ms, ${readFileSync(out).length} B`);
  });
});

// ---------------------------------------------------------------------------------------------
describe('playback in three.js (headless Chromium)', { skip: SKIP_CHROMIUM }, () => {
  let server, browser, page;
  const n = 30, fps = 30;
  const track = syntheticTrack(n, fps, { gap: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29] });
  const glbs = {};

  before(async () => {
    const avatar = await syntheticAvatar();
    glbs.synthetic = { avatar, glb: await exportAnimationGlb({ avatar, frames: track.frames, fps }) };
    glbs.default = { glb: await exportAnimationGlb({ frames: track.frames, fps }) };
    server = await serveRepo({ '/synthetic.glb': Buffer.from(glbs.synthetic.glb), '/default.glb': Buffer.from(glbs.default.glb) });
    browser = await launchChromium();
    page = await browser.newPage();
    await page.goto(server.url('/tests/browser/export-playback.html'));
    await page.waitForFunction(() => window.ready === true);
  });
  after(async () => {
    await browser?.close();
    server?.close();
  });

  test('the page import map agrees with IMPORT_MAP', () => {
    const html = readFileSync(join(ROOT, 'tests', 'browser', 'export-playback.html'), 'utf8');
    const map = JSON.parse(/<script type="importmap">([\s\S]*?)<\/script>/.exec(html)[1]);
    for (const [k, v] of Object.entries(map.imports)) if (k in IMPORT_MAP.imports) assert.equal(v, IMPORT_MAP.imports[k], k);
    for (const v of Object.values(map.imports)) assert.ok(existsSync(join(ROOT, v)), v);
  });

  test('the exporter runs in the browser (default avatar by URL) and writes the same bytes as in Node', async () => {
    const b64 = await page.evaluate(([frames, f]) => window.exportInPage(frames, f), [track.frames, fps]);
    const inPage = Buffer.from(b64, 'base64');
    assert.equal(inPage.length, glbs.default.glb.length);
    assert.ok(inPage.equals(Buffer.from(glbs.default.glb)), 'same bytes');
  });

  test('hand-made avatar: influences and head rotation are the exported keys', async () => {
    const keyTimes = [0, 3, 10, 19, 22, 26].map((i) => track.frames[i].time);
    const res = await page.evaluate(([t]) => window.playback('/synthetic.glb', t, 'Head'), [keyTimes]);
    assert.equal(res.clips.length, 1);
    assert.equal(res.clips[0].name, 'aumotion');
    assert.ok(res.clips[0].tracks.every((k) => k.keys === n), JSON.stringify(res.clips[0].tracks));
    assert.ok(res.headFound);
    const filled = fillFaceGaps(track.frames, { fps });
    const doc = await readAvatar(glbs.synthetic.avatar);
    const rest = headWorld(doc, { rotation: doc.getRoot().listNodes().find((x) => x.getName() === 'Head').getRotation() }).r;
    [0, 3, 10, 19, 22, 26].forEach((i, j) => {
      const s = res.samples[j];
      const a = filled.aus[i];
      assert.ok(Math.abs(s.morph['Head/jawOpen'] - a[au('jawOpen')]) < 1e-3, `frame ${i} jawOpen ${s.morph['Head/jawOpen']} vs ${a[au('jawOpen')]}`);
      assert.ok(Math.abs(s.morph['Head/eyeBlink_L'] - a[au('eyeBlinkLeft')]) < 1e-3);
      assert.ok(Math.abs(s.morph['Head/mouthUpperUpRight'] - a[au('mouthUpperUp')]) < 1e-3);
      assert.equal(s.morph['Head/unrelatedShape'], 0);
      assert.ok(Math.abs(s.morph['Teeth/jawOpen'] - a[au('jawOpen')]) < 1e-3);
      assert.ok(qAngle(s.head, qmul(Array.from(filled.quaternions[i]), rest)) < 0.05, `frame ${i}`);
    });
  });

  // The exporter and the rig must agree: same head node, pivot and morph binding.
  const rigCases = [
    { name: 'hand-made, head origin outside its mesh', route: '/outside.glb', make: () => syntheticAvatar({ originOutside: true }) },
    { name: 'default avatar', route: '/public/avatars/aumotion-head.glb', make: () => readFileSync(DEFAULT_AVATAR) },
    { name: 'makehuman head (../shared)', route: '/makehuman.glb', skip: SKIP_SHARED, make: () => readFileSync(join(SHARED, 'avatars', 'makehuman-head', 'mh_head_arkit.glb')) },
  ];
  for (const c of rigCases) {
    test(`the exported clip poses the avatar as the rig does: ${c.name}`, { skip: c.skip }, async () => {
      const avatar = new Uint8Array(await c.make());
      const glb = await exportAnimationGlb({ avatar, frames: track.frames, fps });
      const extra = { [`/exported${c.route}`]: Buffer.from(glb) };
      if (!c.route.startsWith('/public/')) extra[c.route] = Buffer.from(avatar);
      const srv = await serveRepo(extra);
      try {
        const p2 = await browser.newPage();
        await p2.goto(srv.url('/tests/browser/export-playback.html'));
        await p2.waitForFunction(() => window.ready === true);
        const frames = [0, 4, 9, 15, 19, 24];
        const filled = fillFaceGaps(track.frames, { fps });
        const inputs = frames.map((i) => ({ aus: Array.from(filled.aus[i]), quaternion: Array.from(filled.quaternions[i]) }));
        const rig = await p2.evaluate(([u, x]) => window.rigSample(u, x), [c.route, inputs]);
        const played = await p2.evaluate(([u, t, h]) => window.playback(u, t, h), [`/exported${c.route}`, frames.map((i) => track.frames[i].time), rig.headName]);
        assert.ok(played.headFound, `head ${rig.headName}`);
        frames.forEach((i, j) => {
          const a = rig.samples[j], b = played.samples[j];
          assert.ok(qAngle(a.head, b.head) < 0.1, `frame ${i}: head rotation differs by ${qAngle(a.head, b.head)}°`);
          const d = Math.hypot(...a.headPos.map((v, k) => v - b.headPos[k]));
          assert.ok(d < 1e-4, `frame ${i}: head position differs by ${d}`);
          for (const [k, v] of Object.entries(a.morph)) assert.ok(Math.abs(v - (b.morph[k] ?? NaN)) < 1e-3, `frame ${i} ${k}: rig ${v}, clip ${b.morph[k]}`);
        });
        await p2.close();
      } finally {
        srv.close();
      }
    });
  }

  test('default avatar (meshopt): the face moves and the head turns while the clip plays', async () => {
    const times = [0, 0.2, 0.4, 0.6];
    const res = await page.evaluate(([t]) => window.playback('/default.glb', t, 'Head'), [times]);
    assert.ok(res.headFound);
    assert.equal(res.clips[0].name, 'aumotion');
    const names = Object.keys(res.samples[0].morph);
    assert.ok(names.length >= 24);
    const changed = names.filter((k) => Math.abs(res.samples[0].morph[k] - res.samples[2].morph[k]) > 0.05);
    assert.ok(changed.length >= 5, `morphs that changed: ${changed}`);
    assert.ok(qAngle(res.samples[0].head, res.samples[2].head) > 3, 'head rotation changes');
    assert.ok(qAngle(res.samples[1].head, res.samples[3].head) > 1);
  });
});

// ---------------------------------------------------------------------------------------------
// A real DCC tool: Blender (headless) imports the default export and finds the animation.
describe('Blender opens the export', { skip: SKIP_BLENDER }, () => {
  test('the default export: 24 shape-key curves (the moving ones moving) and the head rotation, one key per frame, the clip\'s length', async () => {
    const fps = 30, n = 45;
    const track = syntheticTrack(n, fps);
    const still = au('cheekPuff');
    for (const f of track.frames) f.aus[still] = 0; // one AU that never moves must arrive flat
    const dir = mkdtempSync(join(tmpdir(), 'aumotion-blender-'));
    try {
      const path = join(dir, 'take.glb');
      writeFileSync(path, await exportAnimationGlb({ frames: track.frames, fps }));
      const report = blenderReport(path);
      const face = report.objects.Face;
      assert.ok(face?.shape_keys, `no shape keys on Face: ${JSON.stringify(Object.keys(report.objects))}`);
      assert.deepEqual(face.shape_keys.slice(1), AU_NAMES);
      const seconds = (frame) => frame / report.fps; // Blender places key k at t_k * scene fps
      for (const name of AU_NAMES) {
        const c = face.shape_key_curves[`key_blocks["${name}"].value[0]`];
        assert.ok(c, `no animation curve for ${name}`);
        assert.equal(c.keys, n, `${name}: one key per clip frame`);
        assert.ok(Math.abs(seconds(c.last) - seconds(c.first) - (n - 1) / fps) < 1e-3, `${name} spans the clip`);
        if (name === AU_NAMES[still]) assert.equal(c.max, 0, 'a still AU stays at 0');
        else assert.ok(c.max - c.min > 0.5, `${name} moves (${c.min}..${c.max})`);
      }
      const rot = Object.entries(report.objects.Head.curves).filter(([k]) => k.startsWith('rotation_quaternion'));
      assert.equal(rot.length, 4, 'the head rotation arrives as a quaternion');
      for (const [k, c] of rot) assert.equal(c.keys, n, `${k}: one key per frame`);
      assert.ok(rot.some(([, c]) => c.max - c.min > 0.05), 'the head turns');
    } finally {
      rmSync(dir, { recursive: true, force: true });
    }
  });
});
