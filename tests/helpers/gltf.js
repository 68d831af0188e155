// glTF checks shared by the tests: the Khronos validator and a look inside a .glb's JSON chunk.
import validator from 'gltf-validator';

/** The gltf-validator report for .glb bytes (report.issues.numErrors etc.). */
export function validateGlb(bytes) {
  return validator.validateBytes(new Uint8Array(bytes), { maxIssues: 100 });
}

/** The JSON chunk of a .glb. */
export function glbJson(bytes) {
  const b = Buffer.from(bytes);
  if (b.readUInt32LE(0) !== 0x46546c67) throw new Error('not a .glb');
  const length = b.readUInt32LE(12);
  return JSON.parse(b.subarray(20, 20 + length).toString('utf8'));
}

/** A tiny .glb: one triangle in a mesh `Face` under a node `Head`, with morph targets named `targets` (none: no morph targets). */
export async function tinyGlb(targets = []) {
  const { Document, WebIO } = await import('@gltf-transform/core');
  const doc = new Document();
  const buffer = doc.createBuffer();
  const pos = doc.createAccessor().setType('VEC3').setBuffer(buffer).setArray(new Float32Array([-0.05, 0, 0, 0.05, 0, 0, 0, 0.1, 0.02]));
  const prim = doc.createPrimitive().setAttribute('POSITION', pos);
  for (const name of targets) {
    const d = doc.createAccessor().setType('VEC3').setBuffer(buffer).setArray(new Float32Array([0, 0, 0.01, 0, 0, 0, 0, -0.01, 0]));
    prim.addTarget(doc.createPrimitiveTarget(name).setAttribute('POSITION', d));
  }
  const mesh = doc.createMesh('Face').addPrimitive(prim);
  if (targets.length) mesh.setWeights(targets.map(() => 0));
  doc.createScene().addChild(doc.createNode('Head').setMesh(mesh));
  return new WebIO().writeBinary(doc);
}

/**
 * The avatar files tests/cli.test.js and tests/page-media.test.js feed the CLI and the page,
 * written into `dir`: `own.glb` (3 of our AUs), `no-morphs.glb`, `truncated.glb` (its first half)
 * and `huge.glb` (`hugeBytes` of zeros, sparse on disk).
 */
export async function writeTestAvatars(dir, hugeBytes) {
  const { writeFileSync, truncateSync } = await import('node:fs');
  const { join } = await import('node:path');
  const own = await tinyGlb(['jawOpen', 'eyeBlinkLeft', 'eyeBlinkRight']);
  writeFileSync(join(dir, 'own.glb'), own);
  writeFileSync(join(dir, 'no-morphs.glb'), await tinyGlb());
  writeFileSync(join(dir, 'truncated.glb'), own.subarray(0, own.length >> 1));
  writeFileSync(join(dir, 'huge.glb'), '');
  truncateSync(join(dir, 'huge.glb'), hugeBytes);
  return own;
}
