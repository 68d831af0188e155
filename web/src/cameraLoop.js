// The webcam, frame by frame: opens the camera (getUserMedia, its failures as coded AumotionErrors),
// plays it in a <video> that is not in the DOM, and hands each new camera frame to `process` with
// at most one frame in flight: a camera frame that arrives while the last one is still being
// processed, or while `idle()` says no, is skipped, so the output lags by at most one frame instead
// of queuing. stop() ends the loop at once: a frame still in flight is dropped when it returns
// (a generation counter), and so is a stream that the browser grants after stop().
//
//   const loop = new CameraLoop({ process: (video, timeMs) => pipeline.process(video, timeMs),
//     onFrame: (frame, timeMs) => show(frame), onError: (err) => report(err) });
//   await loop.start();  // throws NO_CAMERA / CAMERA_DENIED (after onError)
//   loop.stop();
import { AumotionError } from './aumotionError.js';

/** What the loop asks the camera for. */
export const CAMERA_CONSTRAINTS = Object.freeze({ video: { width: { ideal: 640 }, height: { ideal: 480 }, facingMode: 'user' }, audio: false });

/**
 * A getUserMedia failure as the AumotionError to report (a message for a person).
 * @param {unknown} err what getUserMedia rejected with (a DOMException)
 * @returns {AumotionError} CAMERA_DENIED or NO_CAMERA
 */
export function cameraError(err) {
  const name = /** @type {{ name?: string }} */ (err)?.name;
  const why = name === 'NotAllowedError' ? 'permission to use the camera was denied' : name === 'NotFoundError' || name === 'OverconstrainedError' ? 'no camera was found' : name === 'NotReadableError' ? 'the camera is in use by another application' : /** @type {Error} */ (err)?.message;
  return new AumotionError(name === 'NotAllowedError' ? 'CAMERA_DENIED' : 'NO_CAMERA', `The camera could not start: ${why}.`, { cause: err });
}

export class CameraLoop {
  /**
   * @param {object} opts
   * @param {(video: HTMLVideoElement, timeMs: number) => Promise<any>} opts.process one camera frame
   *   (`timeMs`: the frame's presentation time, ms); never called again before it settles
   * @param {(result: any, timeMs: number) => void} opts.onFrame what `process` resolved, unless the loop stopped meanwhile
   * @param {(err: unknown) => void} opts.onError a failure to open the camera (then also thrown by start()) or of `process`
   * @param {() => boolean} [opts.idle] whether `process` takes a frame now (else the frame is skipped)
   * @param {() => void} [opts.onStart] the stream is open and about to play (before the first frame)
   * @param {MediaStreamConstraints} [opts.constraints]
   */
  constructor({ process, onFrame, onError, idle = () => true, onStart, constraints = CAMERA_CONSTRAINTS }) {
    Object.assign(this, { _process: process, _onFrame: onFrame, _onError: onError, _idle: idle, _onStart: onStart, _constraints: constraints });
    /** The camera's <video> (not in the DOM; a page may show `stream` itself). */
    this.video = Object.assign(document.createElement('video'), { muted: true, playsInline: true });
    /** The open camera stream (null: stopped). */
    this.stream = null;
    this._gen = 0;
    this._callback = null;
    this._starting = null;
  }

  /**
   * Opens the camera and starts the loop; does nothing while it runs. Concurrent calls share one
   * start (a double click must not open two streams: the first would never stop).
   * @returns {Promise<void>}
   */
  start() {
    this._starting ??= this._open().finally(() => { this._starting = null; });
    return this._starting;
  }

  async _open() {
    if (this.stream) return;
    if (!navigator.mediaDevices?.getUserMedia) {
      throw this._report(new AumotionError('NO_CAMERA', 'This browser gives no camera access here (getUserMedia needs a secure https:// or localhost page).'));
    }
    const gen = ++this._gen;
    let stream;
    try {
      stream = await navigator.mediaDevices.getUserMedia(this._constraints);
    } catch (err) {
      throw this._report(cameraError(err));
    }
    if (gen !== this._gen) { // stop() was called while the browser was asking
      for (const track of stream.getTracks()) track.stop();
      return;
    }
    this.stream = stream;
    this.video.srcObject = stream;
    this._onStart?.();
    await this.video.play();
    this._schedule(gen);
  }

  /** Stops the loop and the camera (a frame still in flight is dropped when it returns). */
  stop() {
    this._gen++;
    if (this._callback != null) this.video.cancelVideoFrameCallback?.(this._callback);
    this._callback = null;
    for (const track of this.stream?.getTracks() ?? []) track.stop();
    this.stream = null;
    this.video.srcObject = null;
  }

  _report(err) {
    this._onError(err);
    return err;
  }

  _schedule(gen) {
    if (!this.stream || gen !== this._gen) return;
    if (this.video.requestVideoFrameCallback) this._callback = this.video.requestVideoFrameCallback((now) => this._frame(gen, now));
    else requestAnimationFrame((now) => this._frame(gen, now));
  }

  async _frame(gen, timeMs) {
    if (gen === this._gen && this.video.readyState >= 2 && this._idle()) {
      try {
        const result = await this._process(this.video, timeMs);
        if (gen === this._gen) this._onFrame(result, timeMs);
      } catch (err) {
        if (gen === this._gen) this._onError(err);
      }
    }
    this._schedule(gen);
  }
}
