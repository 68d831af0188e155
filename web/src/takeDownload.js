// The files a take downloads as: 'glb' (the avatar with the take as its animation; plain glTF that
// every tool opens, or meshopt-compressed), 'json' (the `aumotion track` document) or 'csv'. The
// take of a processed video stays in the worker (its TrackRecording), so the files are built there
// and only the Blob crosses back.
//
//   const blob = await downloadTake(pipeline, 'glb', { avatar: () => element.avatarBytes(), mirror: true });

/** The formats downloadTake() makes. */
export const DOWNLOAD_FORMATS = Object.freeze(['glb', 'json', 'csv']);

/**
 * @param {import('./aumotionWorkerClient.js').AumotionWorker} pipeline the worker that processed the take
 * @param {'glb'|'json'|'csv'} format
 * @param {{ avatar?: () => Promise<Uint8Array>, mirror?: boolean, compress?: 'none'|'meshopt' }} [opts]
 *   for 'glb': `avatar` gives the avatar's glTF bytes (asked only for a .glb), `mirror` the avatar
 *   as the user's reflection, `compress`
 * @returns {Promise<Blob>}
 */
export async function downloadTake(pipeline, format, { avatar, mirror = false, compress = 'none' } = {}) {
  if (format === 'glb') return pipeline.download('glb', { avatar: await avatar?.(), mirror, compress });
  return pipeline.download(format);
}
