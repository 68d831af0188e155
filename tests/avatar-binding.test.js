// The avatar binding (web/src/avatarBinding.js), Node: reading an avatar source with the size
// limit (bytes, Blob, files on disk), sniffing, and bindAvatar on loader-independent descriptions:
// the head node rule (skinned / unskinned / a head the format names, as a VRM humanoid does), the
// pivot rule and the morph binding (Left/Right/split names, empty targets). Bad avatars (not glTF,
// no morph targets, truncated, over the size limit) through the rig (loadAvatar) and the exporter
// (exportAnimationGlb), which read avatars through this binding: one error, code and message each,
// the same from both, and a good avatar loads and exports afterwards.
// Elsewhere: the rig's own load errors and the page's, tests/avatar-render.test.js; the exporter's,
// tests/export.test.js; the CLI's, tests/cli.test.js; the page's #error, tests/page-media.test.js.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync, rmSync, truncateSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';
import { tinyGlb } from './helpers/gltf.js';
import { samplePhoto } from './helpers/fixtures.js';
import { loadAvatar } from '../web/src/avatarRig.js';
import { exportAnimationGlb } from '../web/src/animationExporter.js';
import { AU_NAMES } from '../web/src/auNames.js';
import { AumotionError } from '../web/src/aumotionError.js';
import { DEFAULT_AVATAR_URL, MAX_AVATAR_BYTES, bindAvatar, readAvatarSource, sniffGltf, unreadableGltf } from '../web/src/avatarBinding.js';

/** An assert.throws/rejects validator: an AumotionError with `code` whose message matches `message` (`what`: the case, in failure messages). */
const fails = (code, message, what) => (e) => {
  const at = what ? `${what}: ` : '';
  assert.ok(e instanceof AumotionError, `${at}expected an AumotionError, got ${e}`);
  assert.equal(e.code, code, `${at}${e.message}`);
  assert.match(e.message, message, what);
  return true;
};
const text = (s) => new TextEncoder().encode(s);

test('readAvatarSource: bytes, Blob/File and files on disk, with the size limit before reading', async () => {
  const glb = await tinyGlb(['jawOpen']);
  assert.equal(MAX_AVATAR_BYTES, 64 * 1024 * 1024);
  const fromBytes = await readAvatarSource(glb);
  assert.equal(fromBytes.bytes.buffer, glb.buffer, 'bytes are not copied');
  assert.deepEqual([fromBytes.label, fromBytes.basePath], ['The avatar file', '']);
  const fromFile = await readAvatarSource(new File([glb], 'my head.glb'));
  assert.deepEqual([fromFile.label, fromFile.bytes], ['The avatar "my head.glb"', glb]);
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-binding-'));
  try {
    writeFileSync(join(dir, 'a b.glb'), glb);
    const url = pathToFileURL(join(dir, 'a b.glb'));
    const disk = await readAvatarSource(url);
    assert.deepEqual([disk.label, disk.bytes], ['The avatar "a b.glb"', new Uint8Array(glb)]);
    assert.deepEqual((await readAvatarSource(join(dir, 'a b.glb'))).bytes, new Uint8Array(glb), 'a path string in Node');
    writeFileSync(join(dir, 'huge.glb'), '');
    truncateSync(join(dir, 'huge.glb'), MAX_AVATAR_BYTES + 1024 * 1024); // sparse: refused on its size, never read
    await assert.rejects(readAvatarSource(pathToFileURL(join(dir, 'huge.glb'))), fails('TOO_LARGE', /^The avatar "huge\.glb" is 65\.0 MB; avatars are limited to 64\.0 MB\.$/));
    await assert.rejects(readAvatarSource(url, { maxBytes: 100 }), fails('TOO_LARGE', new RegExp(`^The avatar "a b\\.glb" is ${glb.length} bytes; avatars are limited to 100 bytes\\.$`)));
    await assert.rejects(readAvatarSource(pathToFileURL(dir)), fails('NOT_GLTF', /: it is a folder\./));
    await assert.rejects(readAvatarSource(pathToFileURL(join(dir, 'nope.glb'))), fails('NOT_FOUND', /^The avatar "nope\.glb" could not be read \(no such file\)\.$/));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
  await assert.rejects(readAvatarSource(new Blob([glb]), { maxBytes: 10 }), fails('TOO_LARGE', /^The avatar file is \d+ bytes; avatars are limited to 10 bytes\.$/));
  await assert.rejects(readAvatarSource(42), fails('BAD_ARGUMENT', /URL, an ArrayBuffer/));
  assert.ok((await readAvatarSource(DEFAULT_AVATAR_URL)).bytes.length > 1000, 'the default avatar reads from the package');
});

test('sniffGltf: GLB, glTF JSON, and one message per kind of wrong file', () => {
  const glb = Uint8Array.from([0x67, 0x6c, 0x54, 0x46, 2, 0, 0, 0, 24, 0, 0, 0, ...new Array(12).fill(0)]);
  assert.deepEqual(sniffGltf(glb), { format: 'glb', json: null, vrm: null });
  assert.deepEqual(sniffGltf(text('\ufeff \n{"asset": {"version": "2.0"}}')), { format: 'gltf', json: { asset: { version: '2.0' } }, vrm: null });
  const notGltf = (what) => new RegExp(`^X is not a glTF 3D model \\(\\.glb or \\.gltf\\)${what}\\. Export the avatar as glTF 2\\.0`);
  const cases = [
    [new Uint8Array(0), notGltf(': it is empty')],
    [Uint8Array.from([0xff, 0xd8, 0xff, 0xe0]), notGltf(': it looks like a JPEG image')],
    [Uint8Array.from([0x89, 0x50, 0x4e, 0x47, 13, 10]), notGltf(': it looks like a PNG image')],
    [text('just some text'), notGltf('')],
    [text('v 0 0 0\nf 1 2 3\n'), notGltf(': it looks like an OBJ file, which has no blend shapes')],
    [text('{"hello": 1}'), notGltf(': it is JSON without a glTF "asset" field')],
    [text('{"asset": '), notGltf(': it is not valid JSON')],
  ];
  for (const [bytes, message] of cases) assert.throws(() => sniffGltf(bytes, 'X'), fails('NOT_GLTF', message));
  const cut = glb.slice(); cut[8] = 200;
  assert.throws(() => sniffGltf(cut, 'X'), fails('PARSE', /^X is a truncated GLB file: its header says 200 bytes, but the file has only 24\. Download or export it again\.$/));
  assert.throws(() => sniffGltf(glb.subarray(0, 6), 'X'), fails('PARSE', /^X is a truncated GLB file: it has only 6 bytes, less than a GLB header\./));
  const parse = unreadableGltf('X', 'glb', new Error('THREE.GLTFLoader: Unsupported asset.'));
  assert.ok(parse instanceof AumotionError && parse.code === 'PARSE');
  assert.equal(parse.message, 'X looks like a GLB file but could not be read: Unsupported asset.');
});

// A measure for described scenes: every node's origin and box from a table ([x, y, z], [min, max]).
const measureFrom = (origins, boxes, whole) => (i) => ({ origin: i < 0 ? [0, 0, 0] : origins[i], box: i < 0 ? whole : boxes[i] ?? { min: [Infinity, Infinity, Infinity], max: [-Infinity, -Infinity, -Infinity] } });
const BOX = { min: [-0.1, 1.5, -0.1], max: [0.1, 1.8, 0.1] };

test('bindAvatar: the head node (best rank, shallowest; joints when skinned; a named head wins) and its pivot', () => {
  const morphSets = [{ names: ['jawOpen'] }];
  // Unskinned: `Neck` (rank 1) holds the head; `Head` (rank 2, holds a mesh) wins; `HeadTop_End` never; no mesh, not eligible.
  const nodes = [
    { name: 'Body', parent: -1 }, { name: 'Neck', parent: 0 }, { name: 'Head', parent: 1, mesh: true },
    { name: 'HeadTop_End', parent: 2, mesh: true }, { name: 'Head.001', parent: 0 },
  ];
  const origins = [[0, 0, 0], [0, 1.4, 0], [0, 1.55, 0], [0, 1.8, 0], [0, 2, 0]];
  let b = bindAvatar({ nodes, morphSets }, { measure: measureFrom(origins, { 2: BOX }, BOX) });
  assert.deepEqual([b.head, b.pivot, b.pivotIsOrigin], [2, [0, 1.55, 0], true]);
  assert.deepEqual(b.headBox, BOX);
  // The same Head with its origin far outside its box (at the feet): the estimated neck.
  b = bindAvatar({ nodes, morphSets }, { measure: measureFrom([[0, 0, 0], [0, 0, 0], [0, -3, 0], [0, 0, 0], [0, 0, 0]], { 2: BOX }, BOX) });
  assert.equal(b.head, 2);
  assert.equal(b.pivotIsOrigin, false);
  assert.ok(b.pivot.every((v, k) => Math.abs(v - [0, 1.575, 0][k]) < 1e-12), String(b.pivot));
  // No ranked node: the scene root, measured as the whole avatar.
  b = bindAvatar({ nodes: [{ name: 'Mesh', parent: -1, mesh: true }], morphSets }, { measure: measureFrom([[0, 0, 0]], {}, BOX) });
  assert.deepEqual([b.head, b.headBox], [-1, BOX]);
  // Equal rank: the shallower; then the first in depth-first order. Names are ranked as three.js sanitizes them (`Head.001` -> `Head001`).
  b = bindAvatar({ nodes: [{ name: 'Group', parent: -1 }, { name: 'head', parent: 0, mesh: true }, { name: 'Head.001', parent: -1, mesh: true }, { name: 'Head', parent: -1, mesh: true }], morphSets }, { measure: measureFrom([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]], {}, BOX) });
  assert.equal(b.head, 2);
  // Skinned: only joints; a joint turns about its own origin; its empty box falls back to the whole avatar's.
  const skinned = [
    { name: 'Armature', parent: -1 }, { name: 'mixamorig:Neck', parent: 0, joint: true }, { name: 'mixamorig:Head', parent: 1, joint: true },
    { name: 'HeadMesh', parent: 0, mesh: true, skinned: true },
  ];
  b = bindAvatar({ nodes: skinned, morphSets }, { measure: measureFrom([[0, 0, 0], [0, 1.4, 0], [0, 9, 0], [0, 0, 0]], {}, BOX) });
  assert.deepEqual([b.head, b.pivot, b.pivotIsOrigin, b.headBox], [2, [0, 9, 0], true, BOX]);
  // A format that names its head (a VRM humanoid's head bone) is not ranked.
  b = bindAvatar({ nodes: skinned, morphSets, head: 1 }, { measure: measureFrom([[0, 0, 0], [0, 1.4, 0], [0, 9, 0], [0, 0, 0]], {}, BOX) });
  assert.deepEqual([b.head, b.pivot], [1, [0, 1.4, 0]]);
});

test('bindAvatar: morph sets to AUs (sides, split pairs, empty targets, expressions), supported/missing, and the errors', () => {
  const nodes = [{ name: 'Face', parent: -1, mesh: true }];
  const measure = measureFrom([[0, 0, 0]], { 0: BOX }, BOX);
  const empty = new Set([3]);
  const b = bindAvatar({
    nodes,
    morphSets: [
      { names: ['blendShape1.eyeBlink_L', 'EyeBlinkRight', 'mouthUpperUpLeft', 'jawOpen', 'mouthUpperUpRight'], moves: (t) => !empty.has(t) },
      { names: ['jawOpen', 'aa', 'cheekPuff'] }, // e.g. a VRM's expressions: "perfect sync" names bind by the same table
    ],
  }, { measure });
  const id = (m) => `${m.set}:${m.target}:${AU_NAMES[m.au]}:${m.name}`;
  assert.deepEqual(b.morphs.map(id), [
    '0:0:eyeBlinkLeft:blendShape1.eyeBlink_L', '0:1:eyeBlinkRight:EyeBlinkRight', '0:2:mouthUpperUp:mouthUpperUpLeft', '0:4:mouthUpperUp:mouthUpperUpRight',
    '1:0:jawOpen:jawOpen', '1:2:cheekPuff:cheekPuff',
  ]);
  assert.deepEqual(b.supported, ['eyeBlinkLeft', 'eyeBlinkRight', 'jawOpen', 'mouthUpperUp', 'cheekPuff'].sort((x, y) => AU_NAMES.indexOf(x) - AU_NAMES.indexOf(y)));
  assert.deepEqual(b.missing, AU_NAMES.filter((a) => !b.supported.includes(a)));
  const bind = (description) => () => bindAvatar(description, { label: 'X', measure });
  assert.throws(bind({ nodes: [{ name: 'Empty', parent: -1 }], morphSets: [] }), fails('NO_MESH', /^X has no mesh: there is nothing to show\.$/));
  assert.throws(bind({ nodes, morphSets: [] }), fails('NO_MORPH_TARGETS', /^X has no morph targets \(blend shapes\), so its face cannot move\. aumotion needs ARKit/));
  assert.throws(bind({ nodes, morphSets: [{ names: ['smile'] }] }), fails('NO_MORPH_TARGETS', /^None of the avatar's 1 morph targets \("smile"\) is one aumotion can drive\./));
  assert.throws(bind({ nodes, morphSets: [{ names: ['jawOpen'], moves: () => false }] }), fails('NO_MORPH_TARGETS', /^X has morph targets named for facial expressions \(jawOpen\), but they do not move any vertex\.$/));
});

// ---- bad avatars through the rig and the exporter ---------------------------------------------

const ONE_FRAME = [{ index: 0, time: 0, face: true, confidence: 1, box: [0, 0, 1, 1], landmarks: null, aus: new Array(24).fill(0.5), pose: { quaternion: [0, 0, 0, 1], yawPitchRoll: [0, 0, 0], translation: [0, 0, -500] } }];

test('API: avatars that are not glTF, have no morph targets, are truncated or too large: loadAvatar and exportAnimationGlb, one message each', async () => {
  const good = await tinyGlb(['jawOpen', 'eyeBlinkLeft']);
  const noMorph = await tinyGlb();
  const notGltf = (what) => new RegExp(`^The avatar file is not a glTF 3D model \\(\\.glb or \\.gltf\\)${what}\\. Export the avatar as glTF 2\\.0 with its blend shapes \\(morph targets\\)\\.$`);
  const cases = [
    ['text', text('this is not a 3D model'), 'NOT_GLTF', notGltf('')],
    ['empty', new Uint8Array(0), 'NOT_GLTF', notGltf(': it is empty')],
    ['JPEG', readFileSync(samplePhoto(1).path), 'NOT_GLTF', notGltf(': it looks like a JPEG image')],
    ['no morph targets', noMorph, 'NO_MORPH_TARGETS', /^The avatar file has no morph targets \(blend shapes\), so its face cannot move\. aumotion needs ARKit blend-shape names such as eyeBlinkLeft, .+\.$/],
    ['truncated', good.subarray(0, good.length >> 1), 'PARSE', new RegExp(`^The avatar file is a truncated GLB file: its header says ${good.length} bytes, but the file has only ${good.length >> 1}\\. Download or export it again\\.$`)],
    ['GLB magic, 10 bytes', good.subarray(0, 10), 'PARSE', /^The avatar file is a truncated GLB file: it has only 10 bytes, less than a GLB header\. Download or export it again\.$/],
    ['GLB magic, garbage', Uint8Array.from([0x67, 0x6c, 0x54, 0x46, 2, 0, 0, 0, 44, 0, 0, 0, ...new Array(32).fill(7)]), 'PARSE', /^The avatar file looks like a GLB file but could not be read: .+/],
  ];
  // The rig and the exporter read avatars through one binding (avatarBinding.js): the same error, code and message.
  for (const [what, bytes, code, message] of cases) {
    await assert.rejects(loadAvatar(bytes), fails(code, message, `loadAvatar: ${what}`));
    await assert.rejects(exportAnimationGlb({ avatar: bytes, frames: ONE_FRAME, fps: 30 }), fails(code, message, `exportAnimationGlb: ${what}`));
  }
  // Over the size limit (a small maxBytes stands in for a huge file): refused before parsing.
  const over100 = new RegExp(`^The avatar file is ${good.length} bytes; avatars are limited to 100 bytes\\.$`);
  const namedOver100 = new RegExp(`^The avatar "big\\.glb" is ${good.length} bytes; avatars are limited to 100 bytes\\.$`);
  for (const [what, source, message] of [['bytes', good, over100], ['Blob', new Blob([good]), over100], ['File', new File([good], 'big.glb'), namedOver100]]) {
    await assert.rejects(loadAvatar(source, { maxBytes: 100 }), fails('TOO_LARGE', message, `loadAvatar TOO_LARGE: ${what}`));
    await assert.rejects(exportAnimationGlb({ avatar: source, frames: ONE_FRAME, maxBytes: 100 }), fails('TOO_LARGE', message, `exportAnimationGlb TOO_LARGE: ${what}`));
  }
  // The default limit is the one MAX_AVATAR_BYTES (64 MB) for both, checked on the size before any byte is read.
  const huge = { size: MAX_AVATAR_BYTES + 1024 * 1024, name: 'huge.glb', arrayBuffer: () => assert.fail('read a file over the limit') };
  const hugeMessage = /^The avatar "huge\.glb" is 65\.0 MB; avatars are limited to 64\.0 MB\.$/;
  await assert.rejects(loadAvatar(huge), fails('TOO_LARGE', hugeMessage, 'loadAvatar: default limit'));
  await assert.rejects(exportAnimationGlb({ avatar: huge, frames: ONE_FRAME }), fails('TOO_LARGE', hugeMessage, 'exportAnimationGlb: default limit'));
  // Usable afterwards: the good avatar loads and exports.
  const rig = await loadAvatar(good);
  assert.deepEqual(rig.supported, ['eyeBlinkLeft', 'jawOpen']);
  const glb = await exportAnimationGlb({ avatar: good, frames: ONE_FRAME, fps: 30 });
  assert.ok(glb.length > good.length);
});
