// The default avatar as committed (public/avatars/aumotion-head.glb, built by
// models/avatar/build_avatar.js): a valid, small glb whose 24 morph targets carry our AU ids and
// move the right part of the face, on the right side. Always runs: needs only node_modules.
import test from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { NodeIO } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { MeshoptDecoder } from 'meshoptimizer';
import validator from 'gltf-validator';
import { AU_NAMES } from '../web/src/auNames.js';
import { ROOT } from './helpers/fixtures.js';

const GLB = join(ROOT, 'public', 'avatars', 'aumotion-head.glb');
const bytes = readFileSync(GLB);
await MeshoptDecoder.ready;
const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies({ 'meshopt.decoder': MeshoptDecoder });
const doc = await io.readBinary(new Uint8Array(bytes));
const root = doc.getRoot();
const nodeNamed = (name) => root.listNodes().find((n) => n.getName() === name);

const MM = 0.001;

function summary(report) {
  const { numErrors, numWarnings, numInfos } = report.issues;
  const first = report.issues.messages.filter((m) => m.severity === 0).slice(0, 5).map((m) => `${m.code} ${m.pointer}: ${m.message}`);
  return `${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos${first.length ? ': ' + first.join('; ') : ''}`;
}

// Head-space geometry of the face mesh: positions, and per AU the displacement of every vertex.
const head = nodeNamed('Head');
const face = head?.listChildren().find((n) => n.getMesh()?.listPrimitives().some((p) => p.listTargets().length));
function headSpace() {
  const m = face.getMatrix(); // Face relative to Head: translation + uniform scale (quantization)
  const s = Math.hypot(m[0], m[1], m[2]);
  const verts = []; // { prim, p: [x,y,z] }
  const disp = AU_NAMES.map(() => []); // per AU: [dx,dy,dz] per vertex, in the order of verts
  const el = [0, 0, 0];
  for (const prim of face.getMesh().listPrimitives()) {
    const pos = prim.getAttribute('POSITION');
    const targets = prim.listTargets();
    for (let i = 0; i < pos.getCount(); i++) {
      pos.getElement(i, el);
      verts.push({ prim: prim.getMaterial().getName(), p: [m[12] + s * el[0], m[13] + s * el[1], m[14] + s * el[2]] });
      targets.forEach((t, k) => { t.getAttribute('POSITION').getElement(i, el); disp[k].push([s * el[0], s * el[1], s * el[2]]); });
    }
  }
  return { verts, disp };
}

test('the glb is at most 2 MB and passes the glTF validator', async () => {
  assert.ok(bytes.length <= 2 * 1024 * 1024, `${bytes.length} bytes`);
  const report = await validator.validateBytes(new Uint8Array(bytes), { maxIssues: 100 });
  assert.equal(report.issues.numErrors, 0, summary(report));
  // The validator cannot look inside EXT_meshopt_compression: validate the decoded data as well.
  const plainDoc = await io.readBinary(new Uint8Array(bytes));
  for (const ext of plainDoc.getRoot().listExtensionsUsed()) if (ext.extensionName === 'EXT_meshopt_compression') ext.dispose();
  const plain = await validator.validateBytes(new Uint8Array(await io.writeBinary(plainDoc)), { maxIssues: 100 });
  assert.equal(plain.issues.numErrors, 0, `decoded: ${summary(plain)}`);
  const used = root.listExtensionsUsed().map((e) => e.extensionName).sort();
  assert.deepEqual(used, ['EXT_meshopt_compression', 'KHR_mesh_quantization']);
});

test('asset metadata, the AumotionAvatar root and the Head node', () => {
  // (gltf-transform's reader drops `generator`: read the GLB's JSON chunk)
  assert.equal(bytes.readUInt32LE(0), 0x46546c67, 'glTF magic');
  const json = JSON.parse(bytes.toString('utf8', 20, 20 + bytes.readUInt32LE(12)));
  const asset = json.asset;
  assert.equal(asset.generator, 'aumotion build_avatar.js');
  assert.match(asset.copyright, /MakeHuman/);
  assert.match(asset.copyright, /CC0/);
  const scene = root.getDefaultScene() ?? root.listScenes()[0];
  const tops = scene.listChildren();
  assert.equal(tops.length, 1);
  assert.equal(tops[0].getName(), 'AumotionAvatar');
  const extras = tops[0].getExtras().aumotion;
  assert.deepEqual(extras.auNames, [...AU_NAMES]);
  assert.equal(extras.source, 'anny 0.6.2 (MakeHuman CC0)');
  assert.ok(head, 'a node named Head');
  assert.equal(head.getParentNode(), tops[0], 'Head is a child of AumotionAvatar');
  assert.ok(face, 'a mesh with morph targets under Head');
  for (const n of root.listNodes()) if (n.getMesh()) {
    let p = n; while (p && p !== head) p = p.getParentNode();
    assert.equal(p, head, `mesh node ${n.getName()} is under Head`);
  }
  // The pivot is the neck: below the face, inside the neck (Head's origin is the Head-space origin).
  const { verts } = headSpace();
  const ys = verts.map((v) => v.p[1]), zs = verts.map((v) => v.p[2]);
  assert.ok(Math.min(...ys) < 0 && Math.max(...ys) > 0.2, 'the origin is near the bottom of the head and neck');
  assert.ok(Math.min(...zs) < 0 && Math.max(...zs) > 0.1, 'the origin is inside the neck, the face in front (+z)');
});

test('24 morph targets named by our AU ids, on every primitive of the face mesh', () => {
  const mesh = face.getMesh();
  assert.deepEqual(mesh.getExtras().targetNames, [...AU_NAMES]);
  assert.equal(mesh.getWeights().length, AU_NAMES.length);
  const names = mesh.listPrimitives().map((p) => p.getMaterial().getName()).sort();
  assert.deepEqual(names, ['eyelashes', 'skin', 'teeth', 'tongue']);
  for (const prim of mesh.listPrimitives()) {
    assert.equal(prim.listTargets().length, AU_NAMES.length, prim.getMaterial().getName());
    assert.deepEqual(prim.getExtras().targetNames, [...AU_NAMES], prim.getMaterial().getName());
  }
  // Eyes are separate and have no targets (no blink target moves them).
  for (const name of ['EyeLeft', 'EyeRight']) {
    const eye = nodeNamed(name);
    assert.ok(eye?.getMesh(), name);
    for (const p of eye.getMesh().listPrimitives()) assert.equal(p.listTargets().length, 0);
  }
});

test('eyes: the left eye (own left) is on +x, with a dark pupil in front and a white sclera', () => {
  const l = nodeNamed('EyeLeft').getTranslation(), r = nodeNamed('EyeRight').getTranslation();
  assert.ok(l[0] > 0.02 && r[0] < -0.02 && Math.abs(l[0] + r[0]) < 1e-6, `eyes at x ${l[0]}, ${r[0]}`);
  const prim = nodeNamed('EyeLeft').getMesh().listPrimitives()[0];
  const pos = prim.getAttribute('POSITION'), col = prim.getAttribute('COLOR_0');
  assert.ok(col, 'eye colours');
  const el = [], c = [];
  let front = -1, frontZ = -Infinity, bright = 0;
  for (let i = 0; i < pos.getCount(); i++) {
    pos.getElement(i, el); col.getElement(i, c);
    if (el[2] > frontZ) { frontZ = el[2]; front = i; }
    if (c[0] > 0.7 && c[1] > 0.7 && c[2] > 0.7) bright++;
  }
  col.getElement(front, c);
  assert.ok(c[0] < 0.02 && c[1] < 0.02 && c[2] < 0.02, `pupil colour ${c}`);
  assert.ok(bright > pos.getCount() / 4, 'a white sclera');
});

test('each AU moves the face where it should, on the right side', () => {
  const { verts, disp } = headSpace();
  const eyeL = nodeNamed('EyeLeft').getTranslation(), eyeR = nodeNamed('EyeRight').getTranslation();
  const eyeY = (eyeL[1] + eyeR[1]) / 2;
  let nose = null; // the nose tip: the skin's most forward vertex
  for (const v of verts) if (v.prim === 'skin' && (!nose || v.p[2] > nose[2])) nose = v.p;
  assert.ok(nose[1] < eyeY - 0.02 && Math.abs(nose[0]) < 1e-3, `nose tip ${nose}`);

  AU_NAMES.forEach((au, k) => {
    const d = disp[k];
    let total = 0, max = 0, plus = 0, minus = 0, sx = 0;
    const c = [0, 0, 0];
    d.forEach((v, i) => {
      const m = Math.hypot(v[0], v[1], v[2]);
      if (m === 0) return;
      const p = verts[i].p;
      total += m; max = Math.max(max, m); sx += v[0];
      c[0] += m * p[0]; c[1] += m * p[1]; c[2] += m * p[2];
      if (p[0] > 2 * MM) plus += m; else if (p[0] < -2 * MM) minus += m;
    });
    assert.ok(max > 1 * MM, `${au}: largest displacement ${max} m`);
    c.forEach((x, j) => { c[j] = x / total; });
    const at = `${au}: centre of motion (${c.map((x) => (x * 1000).toFixed(0)).join(', ')}) mm`;
    const side = au.endsWith('Left') ? 1 : au.endsWith('Right') ? -1 : 0;

    if (/^eye(Blink|Wide)/.test(au)) {
      const eye = side > 0 ? eyeL : eyeR;
      assert.ok(Math.abs(c[1] - eye[1]) < 15 * MM && Math.abs(c[0] - eye[0]) < 15 * MM, `${at}, near the eye`);
      assert.ok(c[1] > nose[1], `${at}, above the nose tip`);
    } else if (au.startsWith('brow')) {
      assert.ok(c[1] > eyeY && Math.abs(c[0]) > 15 * MM, `${at}, above the eye`);
    } else if (au === 'noseSneer') {
      assert.ok(c[1] > nose[1] - 15 * MM && c[1] < eyeY && Math.abs(c[0]) < 5 * MM, `${at}, at the nose`);
    } else {
      assert.ok(/^(jaw|mouth|cheek)/.test(au), au);
      assert.ok(c[1] < nose[1], `${at}, below the nose tip`);
    }
    if (au === 'jawLeft' || au === 'jawRight') {
      // the whole jaw shifts: toward +x for jawLeft (the subject's own left)
      assert.ok(side * sx / total > 0.5, `${au}: moves the jaw toward ${side > 0 ? '+' : '-'}x (${(sx / total).toFixed(2)})`);
    } else if (side) {
      const own = side > 0 ? plus : minus;
      assert.ok(own / total > 0.7, `${au}: ${(100 * own / total).toFixed(0)}% of the motion on ${side > 0 ? '+' : '-'}x`);
    } else {
      assert.ok(Math.abs(plus - minus) / total < 0.1, `${au}: symmetric (+x ${plus / total}, -x ${minus / total})`);
    }
  });

  // jawOpen carries the lower teeth and the tongue; blinks carry the eyelashes.
  const moved = (k, prim) => verts.some((v, i) => v.prim === prim && Math.hypot(...disp[k][i]) > 1 * MM);
  assert.ok(moved(AU_NAMES.indexOf('jawOpen'), 'teeth') && moved(AU_NAMES.indexOf('jawOpen'), 'tongue'), 'jawOpen moves teeth and tongue');
  assert.ok(moved(AU_NAMES.indexOf('eyeBlinkLeft'), 'eyelashes'), 'eyeBlinkLeft moves the eyelashes');
});

test('normals are unit length, agree with the winding, and the skin faces outward', () => {
  for (const prim of face.getMesh().listPrimitives()) {
    const name = prim.getMaterial().getName();
    const pos = prim.getAttribute('POSITION'), nrm = prim.getAttribute('NORMAL'), idx = prim.getIndices().getArray();
    const n = [];
    for (let i = 0; i < nrm.getCount(); i++) {
      nrm.getElement(i, n);
      const l = Math.hypot(n[0], n[1], n[2]);
      assert.ok(Math.abs(l - 1) < 0.02, `${name}: normal ${i} has length ${l}`);
    }
    // Each triangle's winding (counter-clockwise = front) agrees with its vertices' normals, and the
    // signed volume is positive (counter-clockwise seen from outside).
    const a = [], b = [], c = [], na = [], nb = [], nc = [];
    let agree = 0, volume = 0;
    for (let t = 0; t < idx.length; t += 3) {
      pos.getElement(idx[t], a); pos.getElement(idx[t + 1], b); pos.getElement(idx[t + 2], c);
      nrm.getElement(idx[t], na); nrm.getElement(idx[t + 1], nb); nrm.getElement(idx[t + 2], nc);
      const u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]], v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
      const fn = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
      if (fn[0] * (na[0] + nb[0] + nc[0]) + fn[1] * (na[1] + nb[1] + nc[1]) + fn[2] * (na[2] + nb[2] + nc[2]) > 0) agree++;
      volume += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    assert.ok(agree / (idx.length / 3) > 0.97, `${name}: ${(100 * agree / (idx.length / 3)).toFixed(1)}% of triangles agree with their normals`);
    assert.ok(volume > 0, `${name}: signed volume ${volume} (inside out?)`);
  }
});
