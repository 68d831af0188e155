// The one error type of the package. Every failure a caller can act on is an AumotionError whose
// `code` is one of ERROR_CODES (the list below is the documentation): the page, the element's
// `error` event and the CLI choose what to say and do from the code, never from the message, and
// the worker sends errors across by code (toErrorData / fromErrorData), so an error thrown in the
// worker is the same error in the page. No dependencies, so Node's CLI imports it without three.js.

export const ERROR_CODES = Object.freeze({
  // What the caller passed
  BAD_ARGUMENT: 'a function got a value it does not take (type, length, frame size, range)',
  BAD_OPTION: 'an option has an unknown name or a value out of range',
  BAD_ATTRIBUTE: 'an `<aumotion-avatar>` attribute has a value it does not take',
  // Loading the models and the WebAssembly core
  FETCH: 'a file (model, core, avatar) could not be downloaded or read',
  MODEL: 'a model file or the WebAssembly core is corrupt, truncated or of another version (or build)',
  OUT_OF_MEMORY: 'WebAssembly memory ran out',
  // The user's media (a video or image file)
  NOT_FOUND: 'no such file',
  EMPTY: 'the file is empty or has no frames',
  NOT_MEDIA: 'not a video or image (or its headers are corrupt)',
  NO_VIDEO: 'the file has no video track',
  CODEC: 'a video codec this browser cannot decode',
  DECODE: 'the data is corrupt mid-stream',
  TRUNCATED: 'the file ends before the frames its header describes',
  NO_FFMPEG: 'ffmpeg/ffprobe are not installed (Node)',
  TOO_LARGE: 'a file (video, avatar) is over the size limit',
  CANCELLED: 'the caller cancelled the work',
  // The camera and the display
  NO_CAMERA: 'no camera, or no camera access on this page (needs https:// or localhost)',
  CAMERA_DENIED: 'the user or the browser denied the camera',
  NO_WEBGL: 'WebGL is unavailable or its context was lost (tracking still works)',
  // Avatars
  NOT_GLTF: 'the avatar is not a .glb / .gltf file',
  PARSE: 'glTF, but it cannot be read (truncated, bad JSON, an unsupported required extension)',
  NO_MESH: 'the avatar has no mesh',
  NO_MORPH_TARGETS: 'the avatar has none of the 24 AU morph targets',
  NO_AVATAR: 'no avatar is loaded',
  UNSUPPORTED: 'the avatar is of a kind this operation does not take (a .glb export of a VRM avatar: export a .vrma)',
  // Results
  NO_FACE: 'no face was found in any frame',
  NO_FRAMES: 'there are no frames to export',
  NO_RESULT: 'nothing has been processed yet (no video, no take)',
  NOT_TRACK: 'not an aumotion track document of this version',
  // State
  BUSY: 'the pipeline is busy with other work (a video)',
  DISPOSED: 'the object was disposed',
  WORKER: 'the worker could not start or stopped',
  INTERNAL: 'a bug in aumotion: please report it with the message',
});

export class AumotionError extends Error {
  /**
   * @param {keyof typeof ERROR_CODES} code
   * @param {string} message what went wrong, for a person (the code is for programs)
   * @param {{ cause?: unknown }} [opts]
   */
  constructor(code, message, opts) {
    super(message, opts);
    if (!Object.hasOwn(ERROR_CODES, code)) throw new TypeError(`aumotion: unknown error code ${code}`);
    this.name = 'AumotionError';
    this.code = code;
  }
}

/** A structured-clone-safe form of any thrown value: `{ code, message }` (INTERNAL for foreign errors). */
export function toErrorData(err) {
  if (err instanceof AumotionError) return { code: err.code, message: err.message };
  return { code: 'INTERNAL', message: String(err?.message ?? err) };
}

/** The AumotionError that toErrorData() described. */
export function fromErrorData(data) {
  const code = Object.hasOwn(ERROR_CODES, data?.code) ? data.code : 'INTERNAL';
  return new AumotionError(code, String(data?.message ?? 'unknown error'));
}

/** `err` as an AumotionError: itself, or wrapped with `code` (its message kept, itself the cause). */
export function asAumotionError(err, code = 'INTERNAL') {
  return err instanceof AumotionError ? err : new AumotionError(code, String(err?.message ?? err), { cause: err });
}
