// What a file's first bytes say it is, for clear "not a video" / "truncated" errors (the browser's
// and Node's decoders both report these cases only as a generic failure).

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
