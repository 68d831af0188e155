// Keyframe channels of a glTF animation (gltf-transform), written the same way by the .glb exporter
// (animationExporter.js) and the .vrma exporter (vrmaExporter.js): one shared time input per
// animation, LINEAR samplers, accessors in the document's first buffer.

/**
 * The animation's key times (the API's ms -> glTF's seconds) as its shared input accessor.
 * @param {import('@gltf-transform/core').Document} doc
 * @param {string} name the animation's name (the accessor is `${name}_time`)
 * @param {ArrayLike<number>} timesMs
 */
export function keyTimes(doc, name, timesMs) {
  return doc.createAccessor(`${name}_time`).setType('SCALAR').setArray(Float32Array.from(timesMs, (ms) => ms / 1000)).setBuffer(doc.getRoot().listBuffers()[0]);
}

/**
 * One LINEAR channel: `values` (one key per input time) on `node`'s `path`.
 * @param {import('@gltf-transform/core').Document} doc
 * @param {import('@gltf-transform/core').Animation} anim
 * @param {import('@gltf-transform/core').Accessor} input keyTimes()
 * @param {import('@gltf-transform/core').Node} node
 * @param {'weights'|'rotation'|'translation'|'scale'} path
 * @param {Float32Array} values
 * @param {'SCALAR'|'VEC3'|'VEC4'} type
 */
export function addChannel(doc, anim, input, node, path, values, type) {
  const buffer = doc.getRoot().listBuffers()[0];
  const output = doc.createAccessor(`${anim.getName()}_${node.getName()}_${path}`).setType(type).setArray(values).setBuffer(buffer);
  const sampler = doc.createAnimationSampler().setInput(input).setOutput(output).setInterpolation('LINEAR');
  anim.addSampler(sampler).addChannel(doc.createAnimationChannel().setTargetNode(node).setTargetPath(path).setSampler(sampler));
}

/**
 * Makes quaternion keys (x, y, z, w per key) sign-continuous, in place: q and -q are the same
 * rotation, but a LINEAR sampler interpolates their components, so a key whose sign flips from
 * the previous one would swing the long way round between them.
 * @param {Float32Array} keys
 * @returns {Float32Array} keys
 */
export function signContinuous(keys) {
  for (let i = 4; i + 4 <= keys.length; i += 4) {
    const dot = keys[i] * keys[i - 4] + keys[i + 1] * keys[i - 3] + keys[i + 2] * keys[i - 2] + keys[i + 3] * keys[i - 1];
    if (dot < 0) for (let k = 0; k < 4; k++) keys[i + k] = -keys[i + k];
  }
  return keys;
}
