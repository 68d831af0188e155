// The pipeline host: runs the pipeline for AumotionWorker (web/src/aumotionWorkerClient.js), in a
// Web Worker (aumotionWorker.js) so the page stays smooth, or in the page itself as the fallback.
// Messages are { id, type, ... } requests and { id, ok, result | error } replies, plus
// { type: 'progress' } events while a video runs.
//
// Frames arrive as transferred ImageBitmap/VideoFrame (never copied): a VideoFrame goes to the core in its
// own 4:2:0 layout where it can (faceTracker.js loadVideoFrame), anything else is read back to RGBA
// (pipeline.js processVideoFrame).
// A dropped video is demuxed and decoded here too (mediabunny + WebCodecs), every frame, and kept as
// a compact TrackRecording; downloads are built here from it, so big data never crosses threads twice.
import { createAumotion } from '../pipeline.js';
import { MAX_TAKE_FRAMES, TrackRecording } from '../trackRecording.js';
import { openVideoFile } from '../videoFileSource.js';
import { exportAnimationGlb } from '../animationExporter.js';
import { exportAnimationVrma } from '../vrmaExporter.js';
import { trackToCsv } from '../trackExport.js';
import { copyFrame } from '../aumotionFrame.js';
import { AuCalibration } from '../auCalibration.js';
import { AumotionError, toErrorData } from '../aumotionError.js';

/** @param {(message: object, transfer?: Transferable[]) => void} post */
export function createPipelineHost(post) {
  let pipeline = null;
  let recording = null; // the last finished video or take: what download() makes files of
  let take = null; // the live take being recorded: { rec, firstTime, started }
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
        // A VideoFrame goes to the core in its own pixel format where it can; an ImageBitmap is read back.
        const frame = await pipeline.processVideoFrame(image, w, h, time);
        if (take) keepInTake(frame, w, h);
        return copyFrame(frame);
      } finally {
        image.close?.();
      }
    },

    /**
     * A live take: `start` records every processed camera frame from now on (times from its first
     * frame, so the take starts at 0), with the AUs as the avatar shows them (`calibration`: the
     * user's { baseline, gain } at the start); `stop` ends it, makes it the one to download, and
     * resolves what processVideo() does (source.fps: the frames' mean rate).
     */
    take({ action, name = 'camera take', calibration }) {
      if (action === 'start') {
        if (take) throw new AumotionError('BUSY', 'a take is already being recorded');
        take = { rec: new TrackRecording({ file: name, width: 0, height: 0, fps: 0 }, { maxFrames: MAX_TAKE_FRAMES }),
          calibration: new AuCalibration(calibration ?? {}), firstTime: null, started: performance.now() };
        return { maxFrames: MAX_TAKE_FRAMES };
      }
      if (action !== 'stop') throw new AumotionError('BAD_ARGUMENT', `unknown take action "${action}"`);
      if (!take) throw new AumotionError('NO_RESULT', 'no take is being recorded');
      const { rec, started } = take;
      take = null;
      const n = rec.length, span = n > 1 ? rec.timeAt(n - 1) / 1000 : 0;
      rec.source.fps = span > 0 ? (n - 1) / span : 0;
      recording = rec;
      return rec.result((performance.now() - started) / 1000);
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
            const frame = await pipeline.processVideoFrame(sample, video.width, video.height, time);
            rec.push(frame);
            if (postFrames) post({ type: 'frame', id, frame: copyFrame(frame) });
            else if (performance.now() - lastPost > 100) latest = copyFrame(frame);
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
      return rec.result((performance.now() - started) / 1000);
    },

    cancel({ target }) { if (target === running) cancelled.add(target); }, // a late cancel is a no-op

    async dispose() {
      await pipeline.dispose();
      pipeline = null;
      recording = null;
      take = null;
    },

    /**
     * Downloads of the last processed video as a Blob: 'json' (the `aumotion track` document), 'csv',
     * 'glb' (`avatar` bytes + the animation; `mirror` as the avatar shows it; `compress` 'none' or
     * 'meshopt', see gltfPackaging.js) or 'vrma' (a VRM Animation, vrmaExporter.js; `mirror`);
     * 'frames': JSON frames.
     */
    async download({ format, avatar, mirror = false, compress = 'none' }) {
      if (!recording) throw new AumotionError('NO_RESULT', 'no video has been processed and no take recorded yet');
      if (format === 'json') return new Blob([...recording.jsonChunks()], { type: 'application/json' });
      if (format === 'csv') return new Blob([trackToCsv({ frames: recording.frames() })], { type: 'text/csv' });
      if (format === 'glb') {
        const glb = await exportAnimationGlb({ avatar, frames: Array.from(recording.frames()), fps: recording.source.fps, mirror, compress });
        return new Blob([glb], { type: 'model/gltf-binary' });
      }
      if (format === 'vrma') {
        const vrma = await exportAnimationVrma({ frames: Array.from(recording.frames()), fps: recording.source.fps, mirror });
        return new Blob([vrma], { type: 'model/gltf-binary' });
      }
      if (format === 'frames') return Array.from(recording.frames());
      throw new AumotionError('BAD_ARGUMENT', `unknown download format "${format}"`);
    },
  };

  /** A camera frame into the live take (the frame size and times come from the first frame). */
  function keepInTake(frame, width, height) {
    if (take.firstTime === null) {
      take.firstTime = frame.time;
      Object.assign(take.rec.source, { width, height });
    }
    const raw = frame.aus;
    frame.aus = take.calibration.apply(raw);
    take.rec.push(frame, frame.time - take.firstTime); // false past MAX_TAKE_FRAMES: the element stops the take there
    frame.aus = raw; // the reply carries the model's AUs: the page calibrates them itself
  }

  return async function dispatch(data) {
    const { id, type } = data;
    const handler = handlers[type];
    try {
      if (!handler) throw new AumotionError('INTERNAL', `the worker got an unknown request "${type}"`);
      if (type !== 'init' && !pipeline) throw new AumotionError(type === 'dispose' ? 'DISPOSED' : 'INTERNAL', 'the worker\'s pipeline is not initialised');
      const result = await handler(data);
      post({ id, ok: true, result }, transferables(result));
    } catch (err) {
      post({ id, ok: false, error: toErrorData(err) }); // by code: the page rebuilds the same AumotionError
    }
  };
}

function transferables(result) {
  if (!result?.curves) return [];
  return Object.values(result.curves).map((a) => a.buffer);
}
