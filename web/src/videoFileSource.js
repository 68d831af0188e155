// Frame-accurate decoding of a video file in the browser (page or worker): mediabunny demuxes
// (MP4/MOV, WebM/MKV, ...) and WebCodecs' VideoDecoder decodes, so every frame is delivered once,
// in presentation order, as fast as the decoder goes (not at playback speed, unlike
// requestVideoFrameCallback, which can skip frames when processing is slower than playback).
//
//   const video = await openVideoFile(file);          // { width, height, fps, frameCount, duration }
//   for await (const { sample, index, time } of video.frames()) { ...; sample.close(); }
import { ALL_FORMATS, BlobSource, Input, VideoSampleSink } from 'mediabunny';
import { AumotionError } from './aumotionError.js';
import { looksLikeMp4, looksLikeText } from './mediaSniff.js';

/** Largest file accepted (a 10-minute 1080p clip is well below). */
export const MAX_VIDEO_BYTES = 4 * 1024 ** 3;

/**
 * @param {Blob} file
 * @returns {Promise<{ width: number, height: number, fps: number, frameCount: number, duration: number, codec: string|null,
 *   frames(): AsyncGenerator<{ sample: import('mediabunny').VideoSample, index: number, time: number }>, close(): void }>}
 */
export async function openVideoFile(file) {
  const name = file.name ? `"${file.name}"` : 'the file';
  if (!file.size) throw new AumotionError('EMPTY', `${name} is empty.`);
  if (file.size > MAX_VIDEO_BYTES) throw new AumotionError('TOO_LARGE', `${name} is larger than ${MAX_VIDEO_BYTES / 1024 ** 3} GB.`);
  const input = new Input({ source: new BlobSource(file), formats: ALL_FORMATS });
  let track;
  try {
    track = await input.getPrimaryVideoTrack();
  } catch (err) {
    const head = new Uint8Array(await file.slice(0, 512).arrayBuffer());
    if (looksLikeMp4(head) && /moov/i.test(err.message)) {
      throw new AumotionError('TRUNCATED', `${name} is truncated or incomplete: its index (the MP4 "moov" box) is missing, e.g. because the recording or the download was interrupted.`);
    }
    if (looksLikeText(head)) throw new AumotionError('NOT_MEDIA', `${name} is not a video: the file contains text.`);
    throw new AumotionError('NOT_MEDIA', `${name} is not a video this page can read (${err.message}).`);
  }
  if (!track) {
    const tracks = await input.getTracks().catch(() => []);
    if (tracks.some((t) => t.isAudioTrack?.() ?? t.type === 'audio')) throw new AumotionError('NO_VIDEO', `${name} has no video track (only audio).`);
    throw new AumotionError('NO_VIDEO', `${name} has no video track this page can read.`);
  }
  const codec = track.codec ?? null;
  if (!(await track.canDecode())) {
    throw new AumotionError('CODEC', `${name} uses a video codec this browser cannot decode (${codec ?? 'unknown'}). Convert it to H.264 MP4 or VP9 WebM.`);
  }
  let stats;
  try {
    stats = await track.computePacketStats();
  } catch (err) {
    throw new AumotionError('NOT_MEDIA', `${name} is corrupt (${err.message}).`);
  }
  // The container's own duration against the frames actually in the file: a file cut short (an
  // interrupted download) keeps its header, so it is refused here rather than half processed.
  const declared = await track.getDurationFromMetadata().catch(() => null);
  const present = stats.packetCount && stats.averagePacketRate > 0 ? stats.packetCount / stats.averagePacketRate : 0;
  if (declared > 0 && present < declared * 0.9 - 0.5) {
    throw new AumotionError('TRUNCATED', `${name} is truncated: its header describes ${declared.toFixed(1)} s of video, but the file ends ${stats.packetCount ? `after ${present.toFixed(1)} s (${stats.packetCount} frames)` : 'before the first frame'}.`);
  }
  if (!stats.packetCount) throw new AumotionError('EMPTY', `${name} has no video frames.`);
  const duration = await track.computeDuration();
  return {
    width: track.displayWidth,
    height: track.displayHeight,
    fps: stats.averagePacketRate,
    frameCount: stats.packetCount,
    duration,
    codec,
    async *frames() {
      const sink = new VideoSampleSink(track);
      let index = 0;
      try {
        for await (const sample of sink.samples()) {
          yield { sample, index, time: sample.timestamp * 1000 };
          index++;
        }
      } catch (err) {
        if (err instanceof AumotionError) throw err;
        throw new AumotionError('DECODE', `${name} could not be decoded after frame ${index} (${err.message}).`);
      }
    },
    close() { input.dispose?.(); },
  };
}

