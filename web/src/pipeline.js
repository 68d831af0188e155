// The aumotion pipeline, one object for the page, the widget, the CLI and the tests:
// frame -> detector + SDM tracker + EPnP (WASM) -> aligned crop (WASM) -> AU regressor (ONNX).
//
//   const aumotion = await createAumotion();
//   const frame = await aumotion.process(rgba, width, height, timeMs);
//   // { index, time, face, mode, confidence, box, landmarks, pose, aus } - reused every call
import { createFaceTracker, frameToJSON } from './faceTracker.js';
import { createAuRegressor, AU_INPUT_SIZE } from './auRegressor.js';
import { AU_NAMES } from './auNames.js';
import { AuSmoother } from './auFilter.js';

export class Aumotion {
  constructor(tracker, regressor, smoother = null) {
    this.tracker = tracker;
    this.regressor = regressor;
    this.smoother = smoother;
    this.index = -1;
  }

  /** Processes one frame; returns the tracker's frame object with `index` and `aus` (or null). */
  async process(pixels, width, height, timeMs = 0) {
    const frame = this.tracker.process(pixels, width, height, timeMs);
    frame.index = ++this.index;
    frame.aus = null;
    if (frame.face && this.regressor) {
      const crop = this.tracker.crop(this.regressor.size ?? AU_INPUT_SIZE);
      if (crop) frame.aus = await this.regressor.run(crop);
      if (frame.aus && this.smoother) frame.aus = this.smoother.filter(frame.aus, timeMs / 1000);
    } else {
      this.smoother?.reset(); // a face that comes back starts without stale history
    }
    return frame;
  }

  /** A new sequence (another video): forgets the tracked face and restarts frame indices. */
  reset() {
    this.tracker.reset();
    this.smoother?.reset();
    this.index = -1;
  }

  async dispose() {
    this.tracker.dispose();
    await this.regressor?.dispose();
  }
}

/**
 * @param {{ tracker?: object, au?: object|false, smoothing?: object|false }} [opts] options for
 *   createFaceTracker and createAuRegressor (`au: false` runs landmarks and pose only), and the
 *   AU 1€ filter ({ minCutoff, beta }; `false` = raw model output).
 */
export async function createAumotion({ tracker = {}, au = {}, smoothing = {} } = {}) {
  const [t, r] = await Promise.all([createFaceTracker(tracker), au === false ? null : createAuRegressor(au)]);
  return new Aumotion(t, r, smoothing === false || au === false ? null : new AuSmoother(smoothing));
}

/** The `aumotion track` JSON for a pipeline frame: tracker fields plus `aus` (24, rounded) or null. */
export function pipelineFrameToJSON(frame) {
  const out = frameToJSON(frame, frame.index);
  out.aus = frame.face && frame.aus ? Array.from(frame.aus, (v) => Math.round(v * 1000) / 1000) : null;
  return out;
}

export { AU_NAMES };
