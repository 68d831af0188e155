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
