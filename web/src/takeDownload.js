// The files a take downloads as: 'glb' (the avatar with the take as its animation; plain glTF that
// every tool opens, or meshopt-compressed), 'vrma' (a VRM Animation, for a VRM avatar: no avatar
// bytes needed, any VRM plays it), 'json' (the `aumotion track` document) or 'csv'. The
// take of a processed video stays in the worker (its TrackRecording), so the files are built there
// and only the Blob crosses back.
//
//   const blob = await downloadTake(pipeline, 'glb', { avatar: () => element.avatarBytes(), mirror: true });

/** The formats downloadTake() makes. */
export const DOWNLOAD_FORMATS = Object.freeze(['glb', 'vrma', 'json', 'csv']);

/**
 * @param {import('./aumotionWorkerClient.js').AumotionWorker} pipeline the worker that processed the take
 * @param {'glb'|'vrma'|'json'|'csv'} format
 * @param {{ avatar?: () => Promise<Uint8Array>, mirror?: boolean, compress?: 'none'|'meshopt' }} [opts]
 *   for 'glb': `avatar` gives the avatar's glTF bytes (asked only for a .glb), `mirror` the avatar
 *   as the user's reflection (also for 'vrma'), `compress`
 * @returns {Promise<Blob>}
 */
export async function downloadTake(pipeline, format, { avatar, mirror = false, compress = 'none' } = {}) {
  if (format === 'glb') return pipeline.download('glb', { avatar: await avatar?.(), mirror, compress });
  if (format === 'vrma') return pipeline.download('vrma', { mirror });
  return pipeline.download(format);
}
