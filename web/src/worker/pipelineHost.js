// The pipeline host: runs the pipeline for AumotionWorker (web/src/aumotionWorkerClient.js), in a
// Web Worker (aumotionWorker.js) so the page stays smooth, or in the page itself as the fallback.
// Messages are { id, type, ... } requests and { id, ok, result | error } replies, plus
// { type: 'progress' } events while a video runs.
//
// Frames arrive as transferred ImageBitmap/VideoFrame (never copied) and are read back to RGBA here.
// A dropped video is demuxed and decoded here too (mediabunny + WebCodecs), every frame, and kept as
// a compact TrackRecording; downloads are built here from it, so big data never crosses threads twice.
import { createAumotion } from '../pipeline.js';
import { PixelReader } from '../pixelReader.js';
import { TrackRecording } from '../trackRecording.js';
import { openVideoFile } from '../videoFileSource.js';
import { exportAnimationGlb } from '../animationExporter.js';
import { trackToCsv } from '../trackExport.js';

/** @param {(message: object, transfer?: Transferable[]) => void} post */
export function createPipelineHost(post) {
  let pipeline = null;
  const reader = new PixelReader();
  let recording = null;
  const cancelled = new Set();
  let running = null; // the id of the video being processed

  const handlers = {
    async init({ options }) {
      pipeline = await createAumotion(options ?? {});
      return { crossOriginIsolated: globalThis.crossOriginIsolated === true, auThreads: pipeline.regressor?.threads ?? 0 };
    },

    async frame({ image, time }) {
      try {
        const w = image.displayWidth ?? image.width, h = image.displayHeight ?? image.height;
        const pixels = reader.read(image, w, h);
        return summarize(await pipeline.process(pixels.data, w, h, time), w, h);
      } finally {
        image.close?.();
      }
    },

    reset() { pipeline.reset(); },
    smoothing({ smoothing }) { pipeline.setSmoothing(smoothing); },

    /** Every frame of a video file; `frames: true` also posts each frame's result ({ type: 'frame' }). */
    async video({ id, file, frames: postFrames = false }) {
      const video = await openVideoFile(file);
      pipeline.reset();
      // Built aside: the last finished video stays the one to download until this one finishes.
      const rec = new TrackRecording({ file: file.name ?? 'video', width: video.width, height: video.height, fps: video.fps, frames: video.frameCount });
      const started = performance.now();
      let lastPost = 0, latest = null;
      running = id;
      try {
        for await (const { sample, index, time } of video.frames()) {
          try {
            if (cancelled.has(id)) break;
            const pixels = reader.read(sample, video.width, video.height);
            const frame = await pipeline.process(pixels.data, video.width, video.height, time);
            rec.push(frame);
            if (postFrames) post({ type: 'frame', id, frame: summarize(frame, video.width, video.height) });
            else if (performance.now() - lastPost > 100) latest = summarize(frame, video.width, video.height);
          } finally {
            sample.close();
          }
          const now = performance.now();
          if (now - lastPost > 100 || index + 1 === video.frameCount) {
            lastPost = now;
            post({ type: 'progress', id, done: index + 1, total: video.frameCount, fps: (index + 1) / ((now - started) / 1000), latest });
          }
        }
      } finally {
        running = null;
        video.close();
        pipeline.reset();
      }
      if (cancelled.delete(id)) return { cancelled: true, frames: rec.length };
      recording = rec;
      return { cancelled: false, source: rec.source, frames: rec.length, seconds: (performance.now() - started) / 1000, curves: rec.curves() };
    },

    cancel({ target }) { if (target === running) cancelled.add(target); }, // a late cancel is a no-op

    async dispose() {
      await pipeline.dispose();
      pipeline = null;
      recording = null;
    },

    /**
     * Downloads of the last processed video as a Blob: 'json' (the `aumotion track` document), 'csv',
     * or 'glb' (`avatar` bytes + the animation; `mirror` as the avatar shows it; `compress` 'none' or
     * 'meshopt', see gltfPackaging.js); 'frames': JSON frames.
     */
    async download({ format, avatar, mirror = false, compress = 'none' }) {
      if (!recording) throw new Error('aumotion: no processed video yet');
      if (format === 'json') return new Blob([...recording.jsonChunks()], { type: 'application/json' });
      if (format === 'csv') return new Blob([trackToCsv({ frames: recording.frames() })], { type: 'text/csv' });
      if (format === 'glb') {
        const glb = await exportAnimationGlb({ avatar, frames: Array.from(recording.frames()), fps: recording.source.fps, mirror, compress });
        return new Blob([glb], { type: 'model/gltf-binary' });
      }
      if (format === 'frames') return Array.from(recording.frames());
      throw new Error(`aumotion: unknown download format "${format}"`);
    },
  };

  /** What the page needs of a frame: the JSON schema frame (with `aus`), plus per-stage ms. */
  function summarize(frame, width, height) {
    return {
      index: frame.index, time: frame.time, face: frame.face, mode: frame.mode, confidence: frame.confidence,
      box: frame.face ? Array.from(frame.box) : null,
      landmarks: frame.face ? Float32Array.from(frame.landmarks) : null,
      aus: frame.aus ? Float32Array.from(frame.aus) : null,
      pose: frame.face && frame.pose.ok ? { quaternion: Array.from(frame.pose.quaternion), yawPitchRoll: Array.from(frame.pose.yawPitchRoll), translation: Array.from(frame.pose.translation), ok: true } : null,
      ms: { ...frame.ms }, width, height,
    };
  }

  return async function dispatch(data) {
    const { id, type } = data;
    const handler = handlers[type];
    try {
      if (!handler) throw new Error(`aumotion worker: unknown request "${type}"`);
      if (type !== 'init' && !pipeline) throw new Error('aumotion worker: not initialised');
      const result = await handler(data);
      post({ id, ok: true, result }, transferables(result));
    } catch (err) {
      post({ id, ok: false, error: { message: err.message, code: err.code ?? null, name: err.name } });
    }
  };
}

function transferables(result) {
  if (!result?.curves) return [];
  return Object.values(result.curves).map((a) => a.buffer);
}
