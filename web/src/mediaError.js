// Errors about the user's media (a video or image file, a camera), with a stable `code` that the
// page, the widget and the CLI turn into a message. Codes:
//   NOT_FOUND, EMPTY, NOT_MEDIA (not a video/image, or corrupt headers), NO_VIDEO (no video track),
//   CODEC (a codec this browser cannot decode), DECODE (data corrupt mid-stream), TRUNCATED (the
//   file ends before the frames its header describes), NO_FFMPEG (Node), TOO_LARGE, CANCELLED.
export class MediaError extends Error {
  constructor(message, code) {
    super(message);
    this.name = 'MediaError';
    this.code = code;
  }
}

/** Whether the first bytes of a file look like text (UTF-8 without control characters): "not a video". */
export function looksLikeText(bytes) {
  if (!bytes?.length) return false;
  const text = new TextDecoder().decode(bytes).slice(0, bytes.length >= 512 ? -3 : undefined); // a character cut at the end is fine
  return !text.includes('\ufffd') && !/[\x00-\x08\x0e-\x1f\x7f]/.test(text);
}

/** Whether the bytes start like an MP4/MOV file (an `ftyp` box): then a missing `moov` means truncated. */
export function looksLikeMp4(bytes) {
  return bytes?.length >= 8 && String.fromCharCode(bytes[4], bytes[5], bytes[6], bytes[7]) === 'ftyp';
}
