// <aumotion-avatar>: a 3D avatar that mirrors a face, as one HTML element.
//
//   <script type="module">import 'aumotion/element';</script>
//   <aumotion-avatar camera mirror smoothing="0.2,4" src="/my-avatar.glb"></aumotion-avatar>
//
// Attributes: `src` (glTF/GLB or VRM avatar URL; default: the package's avatar), `camera` (start the
// webcam when connected), `mirror` (the avatar acts as your reflection), `smoothing` ("off", or
// "minCutoff,beta" of the AU 1€ filter), `worker="off"` (run the pipeline on the page's thread).
// Events (bubbling, composed): `frame` (detail: an AumotionFrame, aumotionFrame.js, with the calibrated
// AUs, plus `source`: 'camera' or 'video'; one per processed frame, live or of a video), `error` (detail:
// { code, message }, code from ERROR_CODES, aumotionError.js), `avatarload` (detail: { supported, missing }),
// `progress` (detail: { done, total, fps } while a video is processed), `recordingstop` (detail:
// { frames, seconds } when a live take ends: startRecording() / stopRecording()).
// Styling: the element is a block (default 360 x 360 px); `::part(canvas)` and `::part(message)`.
import { loadAvatar } from './avatarRig.js';
import { DEFAULT_AVATAR_URL } from './avatarBinding.js';
import { createAumotionWorker } from './aumotionWorkerClient.js';
import { FaceGapFiller } from './faceGaps.js';
import { AumotionError, asAumotionError } from './aumotionError.js';
import { DEFAULT_SMOOTHING } from './auFilter.js';
import { AvatarView } from './avatarView.js';
import { CameraLoop } from './cameraLoop.js';
import { loadCalibration, saveCalibration } from './calibrationStore.js';
import { RecordedTake } from './recordedTake.js';
import { downloadTake } from './takeDownload.js';

export { DEFAULT_AVATAR_URL };

const TEMPLATE = `<style>
  :host { display: block; position: relative; width: 360px; height: 360px; contain: content; background: var(--aumotion-background, #1d2026); border-radius: var(--aumotion-radius, 8px); overflow: hidden; }
  :host([hidden]) { display: none; }
  canvas { display: block; width: 100%; height: 100%; }
  .message { position: absolute; inset: auto 0 0 0; margin: 0; padding: 0.5em 0.75em; font: 13px/1.4 system-ui, sans-serif; color: #fff; background: rgba(160, 30, 30, 0.85); }
  .message[hidden] { display: none; }
</style><canvas part="canvas"></canvas><p class="message" part="message" role="alert" hidden></p>`;

/**
 * "off" -> false; "0.2,4" -> { minCutoff: 0.2, beta: 4 }; missing -> the default.
 * @param {string|null|undefined} value
 * @returns {{ minCutoff: number, beta: number }|false}
 */
export function parseSmoothing(value) {
  if (value == null || value === '') return { ...DEFAULT_SMOOTHING };
  if (/^(off|false|none|0)$/i.test(value.trim())) return false;
  const [minCutoff, beta] = value.split(/[,\s]+/).map(Number);
  if (!(minCutoff > 0)) throw new AumotionError('BAD_ATTRIBUTE', `aumotion-avatar: smoothing "${value}" is not "off" or "minCutoff,beta"`);
  return { minCutoff, beta: Number.isFinite(beta) ? beta : DEFAULT_SMOOTHING.beta };
}

/**
 * The detail of the `frame` event: the frame (a copy; AUs calibrated on the camera) and its source.
 * @typedef {import('./aumotionFrame.js').AumotionFrame & { source: 'camera'|'video' }} AumotionFrameDetail
 */

export class AumotionAvatarElement extends HTMLElement {
  static observedAttributes = ['src', 'camera', 'mirror', 'smoothing'];

  constructor() {
    super();
    this.attachShadow({ mode: 'open' }).innerHTML = TEMPLATE;
    this._canvas = this.shadowRoot.querySelector('canvas');
    this._message = this.shadowRoot.querySelector('.message');
    /** The AvatarRig in use (null until loaded). */
    this.rig = null;
    /** The pipeline (an AumotionWorker); null until ready. */
    this.pipeline = null;
    /** Per-AU neutral baseline and gain, remembered in localStorage. */
    this.calibration = loadCalibration();
    /** The last processed video or recorded live take: a RecordedTake (the VideoResult's fields, plus `filled`); null until one exists. */
    this.recording = null;
    /** The live take being recorded: { frames, maxFrames } (frames shown so far); null when not recording. */
    this.take = null;
    this._camera = new CameraLoop({
      process: (video, timeMs) => this.pipeline.process(video, timeMs),
      idle: () => Boolean(this.pipeline) && !this.pipeline.busy && !this.pipeline.videoRunning,
      onStart: () => this._cameraStarted(),
      onFrame: (result, timeMs) => this._showLive(result, timeMs),
      onError: (err) => this._fail(asAumotionError(err).code, err.message),
    });
    this._gaps = new FaceGapFiller();
    this._avatarRequest = 0;
    this._filledPose = { quaternion: null, ok: true };
  }

  connectedCallback() {
    if (this._connected) return;
    this._connected = true;
    this._setupView();
    this.ready = this._start();
  }

  disconnectedCallback() {
    // Deferred: moving the element in the DOM disconnects and reconnects it in one task.
    queueMicrotask(() => { if (!this.isConnected) this.dispose(); });
  }

  attributeChangedCallback(name, old, value) {
    if (!this._connected || old === value) return;
    if (name === 'src') this.setAvatar(value || DEFAULT_AVATAR_URL).catch(() => {});
    if (name === 'mirror' && this.rig) this.rig.mirror = this.mirror;
    if (name === 'smoothing') this._applySmoothing();
    if (name === 'camera') (this.hasAttribute('camera') ? this.startCamera() : Promise.resolve(this.stopCamera())).catch(() => {});
  }

  get mirror() { return this.hasAttribute('mirror'); }
  set mirror(on) { this.toggleAttribute('mirror', Boolean(on)); }

  /** The camera's <video> (not in the DOM; a page may show `this.stream` itself). */
  get video() { return this._camera.video; }
  /** The open camera's MediaStream (null: stopped). */
  get stream() { return this._camera.stream; }

  async _start() {
    const avatar = this.setAvatar(this.getAttribute('src') || DEFAULT_AVATAR_URL).catch(() => null);
    try {
      this.pipeline = await createAumotionWorker({ worker: this.getAttribute('worker') !== 'off', smoothing: this._smoothing() });
    } catch (err) {
      this._fail(asAumotionError(err).code, `The face models could not be loaded: ${err.message}`);
      throw err;
    }
    await avatar;
    // _startCamera, not startCamera: that one waits for `ready`, which is this very promise.
    if (this.hasAttribute('camera')) await this._startCamera().catch(() => {});
  }

  _smoothing() {
    try {
      return parseSmoothing(this.getAttribute('smoothing'));
    } catch (err) {
      this._fail('BAD_ATTRIBUTE', err.message);
      return { ...DEFAULT_SMOOTHING };
    }
  }

  _applySmoothing() { this.pipeline?.setSmoothing(this._smoothing()); }

  // ---- rendering ----------------------------------------------------------------------------

  _setupView() {
    try {
      this._view = new AvatarView(this._canvas, { host: this, onContextLost: () => this._fail('NO_WEBGL', 'The 3D view lost its WebGL context; it comes back when the browser restores it.') });
    } catch {
      this._view = null;
      this._fail('NO_WEBGL', 'This browser cannot show the 3D avatar (WebGL is unavailable or disabled). Tracking still works.');
    }
  }

  /** Draws the avatar now (frames are drawn automatically; call after changing the rig yourself). */
  render() {
    this._view?.render();
  }

  /**
   * Loads another avatar (URL, File or bytes). Resolves { supported, missing }; keeps the old one on failure.
   * @param {string|URL|ArrayBuffer|ArrayBufferView|Blob} source
   * @returns {Promise<{ supported: string[], missing: string[] }>}
   */
  async setAvatar(source) {
    this._hideMessage();
    const request = ++this._avatarRequest; // the last avatar asked for wins, not the last to load
    let rig;
    try {
      rig = await loadAvatar(source, { mirror: this.mirror });
    } catch (err) {
      if (request === this._avatarRequest) this._fail(asAumotionError(err).code, err.message);
      throw err;
    }
    if (request !== this._avatarRequest) {
      rig.dispose();
      return { supported: [...rig.supported], missing: [...rig.missing], superseded: true };
    }
    const old = this.rig;
    this.rig = rig;
    this._view?.setRig(rig);
    old?.dispose();
    const detail = { supported: [...rig.supported], missing: [...rig.missing] };
    this.dispatchEvent(new CustomEvent('avatarload', { detail, bubbles: true, composed: true }));
    return detail;
  }

  /** The avatar's glTF bytes (for the exporter), as the rig read them. */
  async avatarBytes() {
    if (!this.rig?.sourceBytes) throw new AumotionError('NO_AVATAR', 'no avatar is loaded');
    return this.rig.sourceBytes;
  }

  /**
   * Poses the avatar from AUs (24, 0..1, or null) and a HeadPose (or null), then draws.
   * @param {ArrayLike<number>|null} aus
   * @param {{ quaternion?: ArrayLike<number>|null, yawPitchRoll?: ArrayLike<number>, ok?: boolean }|null} pose
   */
  applyPose(aus, pose) {
    const t0 = performance.now();
    this.rig?.apply(aus, pose);
    this.lastApplyMs = performance.now() - t0; // the rig stage, for the page's per-stage readout
    this.render();
  }

  // ---- live camera --------------------------------------------------------------------------

  /**
   * Starts the webcam and the live loop. Errors are reported (event + message) and rethrown.
   * @returns {Promise<void>}
   */
  async startCamera() {
    await this.ready?.catch(() => {});
    return this._startCamera();
  }

  _startCamera() {
    if (!this.pipeline && !this.stream) {
      return Promise.reject(this._fail('MODEL', 'The camera cannot start: the face models did not load (see the message above, then reload the page).'));
    }
    return this._camera.start(); // one start at a time, in the loop
  }

  _cameraStarted() {
    this._hideMessage();
    if (!this.pipeline.videoRunning) this.pipeline.reset(); // a video in progress keeps its tracker state
    this._gaps.reset();
  }

  /** Stops the webcam and the live loop (a frame still in flight is dropped when it returns); a take being recorded ends and is kept. */
  stopCamera() {
    if (this.take) this.stopRecording().catch(() => {});
    this._camera.stop();
  }

  _showLive(result, timeMs) {
    if (this.calibration.calibrating && result.aus) this.calibration.addSample(result.aus);
    const aus = this.calibration.apply(result.aus);
    const shown = this._gaps.next(timeMs, result.face ? aus : null, result.pose.ok ? result.pose.quaternion : null);
    this._applyFilled(shown); // in the subject's frame: the rig mirrors when asked

    this._emitFrame(result, aus);
    if (this.take && ++this.take.frames >= this.take.maxFrames) {
      this.stopRecording().catch(() => {});
      this._fail('TOO_LARGE', 'The take reached its length limit (an hour at 30 frames/s); it was stopped and kept.');
    }
  }

  // ---- live takes ---------------------------------------------------------------------------

  /**
   * Starts recording a live take while the camera runs: every camera frame the avatar shows from now
   * on is kept (in the worker), with the AUs as shown (this calibration), timed by the camera frames'
   * timestamps from the take's first frame. stopRecording() ends it; then download() makes its files.
   * @returns {Promise<void>}
   */
  async startRecording() {
    await this.ready;
    if (this.take) return;
    if (!this.stream) throw this._fail('NO_CAMERA', 'Start the camera to record a take.');
    const { baseline, gain } = this.calibration;
    this.take = { frames: 0, maxFrames: Infinity };
    try {
      const { maxFrames } = await this.pipeline.startRecording({ name: 'camera take', calibration: { baseline: Array.from(baseline), gain: Array.from(gain) } });
      if (this.take) this.take.maxFrames = maxFrames;
    } catch (err) {
      this.take = null;
      throw this._fail(asAumotionError(err).code, err.message);
    }
  }

  /**
   * Ends the live take; it becomes `recording` (played back and downloaded like a processed video).
   * Resolves what processVideo() does; dispatches `recordingstop` (detail: { frames, seconds }).
   * @returns {Promise<import('./aumotionWorkerClient.js').VideoResult>}
   */
  async stopRecording() {
    if (!this.take) throw this._fail('NO_RESULT', 'No take is being recorded.');
    this.take = null;
    let result;
    try {
      result = await this.pipeline.stopRecording();
    } catch (err) {
      throw this._fail(asAumotionError(err).code, err.message);
    }
    this.recording = new RecordedTake(result);
    this.dispatchEvent(new CustomEvent('recordingstop', { detail: { frames: result.frames, seconds: result.seconds }, bubbles: true, composed: true }));
    return result;
  }

  _applyFilled({ aus, quaternion }) {
    this._filledPose.quaternion = quaternion;
    this.applyPose(aus, this._filledPose);
  }

  _emitFrame(result, aus, source = 'camera') {
    /** @type {AumotionFrameDetail} */
    const detail = { ...result, aus: aus && Float32Array.from(aus), source }; // `result` is the worker's copy
    this.dispatchEvent(new CustomEvent('frame', { detail, bubbles: true, composed: true }));
  }

  /**
   * Collects a neutral face for `ms` and makes it the baseline (saved). Resolves the sample count.
   * @param {number} [ms]
   * @returns {Promise<number>}
   */
  async calibrateNeutral(ms = 1000) {
    this.calibration.begin();
    await new Promise((r) => setTimeout(r, ms));
    const n = this.calibration.finish();
    if (!n) throw this._fail('NO_FACE', 'Calibration needs your face in view for about a second; no face was seen.');
    saveCalibration(this.calibration);
    return n;
  }

  resetCalibration() {
    this.calibration.reset();
    saveCalibration(this.calibration);
  }

  /**
   * Sets one AU's gain (0..10) and saves it.
   * @param {string} auId one of AU_NAMES
   * @param {number} gain
   */
  setGain(auId, gain) {
    this.calibration.setGain(auId, gain);
    saveCalibration(this.calibration);
  }

  // ---- video files --------------------------------------------------------------------------

  /**
   * Processes every frame of a video file (in the worker). Live tracking pauses meanwhile; the avatar
   * previews the video's expressions. Resolves { cancelled, source, frames, seconds, curves }.
   * The neutral calibration is not applied: it belongs to the camera's user, and a video may show
   * someone else; playback and exports show the model's AUs as they are.
   * @param {File|Blob} file
   * @param {{ onProgress?: (p: { done: number, total: number, fps: number, latest: import('./aumotionFrame.js').AumotionFrame|null }) => void, signal?: AbortSignal }} [opts]
   * @returns {Promise<import('./aumotionWorkerClient.js').VideoResult>}
   */
  async processVideo(file, { onProgress, signal } = {}) {
    await this.ready;
    this._hideMessage();
    let result;
    try {
      let shownAt = 0;
      result = await this.pipeline.processVideo(file, {
        signal,
        onFrame: (f) => {
          this._emitFrame(f, f.aus, 'video');
          const now = performance.now();
          if (now - shownAt > 100) { shownAt = now; this.applyPose(f.aus, f.pose); } // a preview, not every frame
        },
        onProgress: (p) => {
          onProgress?.(p);
          this.dispatchEvent(new CustomEvent('progress', { detail: { done: p.done, total: p.total, fps: p.fps }, bubbles: true, composed: true }));
        },
      });
    } catch (err) {
      throw this._fail(asAumotionError(err).code, err.message);
    }
    this.pipeline.reset();
    this._gaps.reset();
    if (result.cancelled) return result;
    this.recording = new RecordedTake(result);
    if (!this.recording.hasFace) this._fail('NO_FACE', `No face was found in any of the ${result.frames} frames of this video.`);
    return result;
  }

  /**
   * Shows recorded frame `i` of the last video on the avatar (for playback in sync with a <video>).
   * @param {number} i
   */
  showRecordedFrame(i) {
    const pose = this.recording?.poseAt(i);
    if (pose) this._applyFilled(pose);
  }

  /**
   * The recorded frame index at `timeMs` of the last video (nearest frame start at or before it).
   * @param {number} timeMs
   * @returns {number}
   */
  recordedFrameAt(timeMs) {
    return this.recording?.frameAt(timeMs) ?? -1;
  }

  /**
   * A download of the last processed video or recorded take: 'glb' (the avatar with its animation; plain glTF that
   * every tool opens, or `{ compress: 'meshopt' }`; refused with UNSUPPORTED for a VRM avatar), 'vrma' (a
   * VRM Animation, which any VRM plays: the download for a VRM avatar, `rig.vrm`), 'json' (the
   * `aumotion track` document) or 'csv'. Resolves a Blob.
   * @param {'glb'|'vrma'|'json'|'csv'} format
   * @param {{ compress?: 'none'|'meshopt' }} [options]
   * @returns {Promise<Blob>}
   */
  async download(format, { compress = 'none' } = {}) {
    if (!this.recording) throw this._fail('NO_RESULT', 'Process a video or record a take first.');
    return downloadTake(this.pipeline, format, { avatar: () => this.avatarBytes(), mirror: this.mirror, compress });
  }

  /**
   * Same as download('glb', options).
   * @param {{ compress?: 'none'|'meshopt' }} [options]
   * @returns {Promise<Blob>}
   */
  exportGlb(options) { return this.download('glb', options); }

  // ---- errors & teardown -----------------------------------------------------------------------

  _fail(code, message) {
    this._message.textContent = message;
    this._message.hidden = false;
    const err = new AumotionError(code, message);
    this.dispatchEvent(new CustomEvent('error', { detail: { code, message }, bubbles: true, composed: true }));
    return err;
  }

  _hideMessage() {
    if (this._view !== null) this._message.hidden = true; // "no WebGL" stays: it does not go away
  }

  dispose() {
    this.stopCamera();
    this._view?.dispose();
    this.pipeline?.dispose();
    this.pipeline = null;
    this.rig?.dispose();
    this.rig = null;
    this._connected = false;
  }
}

/**
 * Registers <aumotion-avatar> (idempotent).
 * @param {string} [name]
 * @returns {CustomElementConstructor}
 */
export function defineAumotionAvatar(name = 'aumotion-avatar') {
  if (!customElements.get(name)) customElements.define(name, class extends AumotionAvatarElement {});
  return customElements.get(name);
}
