// Errors about an avatar file, shared by the three.js rig and the glTF animation exporter (no
// dependencies, so Node's CLI can import it without three.js). `code` is one of AVATAR_ERROR_CODES.

export const AVATAR_ERROR_CODES = Object.freeze({
  FETCH: 'FETCH', // the URL could not be downloaded
  TOO_LARGE: 'TOO_LARGE', // over the size limit
  NOT_GLTF: 'NOT_GLTF', // not a .glb / .gltf file at all
  PARSE: 'PARSE', // glTF, but it cannot be read (truncated, bad JSON, unsupported required extension)
  NO_MESH: 'NO_MESH', // no mesh in the scene
  NO_MORPH_TARGETS: 'NO_MORPH_TARGETS', // meshes, but none of our 24 AU morph targets
});

export class AvatarError extends Error {
  /** @param {string} message @param {keyof typeof AVATAR_ERROR_CODES} code */
  constructor(message, code) {
    super(message);
    this.name = 'AvatarError';
    this.code = code;
  }
}
