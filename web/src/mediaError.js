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
