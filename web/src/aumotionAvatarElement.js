// <aumotion-avatar>: a 3D avatar that mirrors a face, as one HTML element.
//
//   <script type="module">import 'aumotion/element';</script>
//   <aumotion-avatar camera mirror smoothing="0.2,4" src="/my-avatar.glb"></aumotion-avatar>
//
// Attributes: `src` (glTF/GLB avatar URL; default: the package's avatar), `camera` (start the
// webcam when connected), `mirror` (the avatar acts as your reflection), `smoothing` ("off", or
// "minCutoff,beta" of the AU 1€ filter), `worker="off"` (run the pipeline on the page's thread).
// Events (bubbling, composed): `frame` (detail: one `aumotion track` frame, see README, plus `ms`
// per stage and `source`: 'camera' or 'video'; one per processed frame, live or of a video), `error` (detail: { code, message }), `avatarload` (detail: { supported, missing }),
// `progress` (detail: { done, total, fps } while a video is processed).
// Styling: the element is a block (default 360 x 360 px); `::part(canvas)` and `::part(message)`.
import { AmbientLight, DirectionalLight, HemisphereLight, PerspectiveCamera, Scene, SRGBColorSpace, WebGLRenderer } from 'three';
import { loadAvatar } from './avatarRig.js';
import { createAumotionWorker } from './aumotionWorkerClient.js';
import { AuCalibration } from './auCalibration.js';
import { FaceGapFiller, fillFaceGaps } from './faceGaps.js';
import { trackFrameJSON } from './trackSchema.js';
import { DEFAULT_SMOOTHING } from './auFilter.js';
import { AU_COUNT } from './auNames.js';

export const DEFAULT_AVATAR_URL = new URL('../../public/avatars/aumotion-head.glb', import.meta.url);
const CALIBRATION_KEY = 'aumotion.calibration';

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
  if (!(minCutoff > 0)) throw new RangeError(`aumotion-avatar: smoothing "${value}" is not "off" or "minCutoff,beta"`);
  return { minCutoff, beta: Number.isFinite(beta) ? beta : DEFAULT_SMOOTHING.beta };
}

/**
 * The detail of the `frame` event: one `aumotion track` frame (calibrated AUs), plus the tracker's
 * `mode`, per-stage `ms` and the camera frame's size.
 * @typedef {import('./trackSchema.js').TrackFrame & { source: 'camera'|'video', mode: 'none'|'detected'|'tracked', ms: { track: number, au: number }, width: number, height: number }} AumotionFrameDetail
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
    /** The camera's <video> (not in the DOM; a page may show `this.stream` itself). */
    this.video = Object.assign(document.createElement('video'), { muted: true, playsInline: true });
    this.stream = null;
    this.recording = null;
    this._gaps = new FaceGapFiller();
    this._liveGen = 0;
    this._avatarRequest = 0;
    this._liveCallback = null;
    this._cameraStart = null;
    this._filledPose = { quaternion: null, ok: true };
    this._frameIndex = 0;
  }

  connectedCallback() {
    if (this._connected) return;
    this._connected = true;
    this._setupRenderer();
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

  async _start() {
    const avatar = this.setAvatar(this.getAttribute('src') || DEFAULT_AVATAR_URL).catch(() => null);
    try {
      this.pipeline = await createAumotionWorker({ worker: this.getAttribute('worker') !== 'off', smoothing: this._smoothing() });
    } catch (err) {
      this._fail('MODELS', `The face models could not be loaded: ${err.message}`);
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

  _setupRenderer() {
    try {
      this._renderer = new WebGLRenderer({ canvas: this._canvas, antialias: true, alpha: true, powerPreference: 'low-power' });
    } catch {
      this._renderer = null;
      this._fail('NO_WEBGL', 'This browser cannot show the 3D avatar (WebGL is unavailable or disabled). Tracking still works.');
      return;
    }
    this._renderer.outputColorSpace = SRGBColorSpace;
    this._scene = new Scene();
    this._scene.add(new HemisphereLight(0xffffff, 0x404050, 1.6), new AmbientLight(0xffffff, 0.3));
    const key = new DirectionalLight(0xffffff, 2.2);
    key.position.set(0.5, 0.8, 1.5);
    this._scene.add(key);
    this._camera = new PerspectiveCamera(25, 1, 0.01, 100);
    this._resize = new ResizeObserver(() => this._fit());
    this._resize.observe(this);
    this._canvas.addEventListener('webglcontextlost', (e) => { e.preventDefault(); this._fail('NO_WEBGL', 'The 3D view lost its WebGL context; it comes back when the browser restores it.'); });
  }

  _fit() {
    if (!this._renderer) return;
    const w = Math.max(1, this.clientWidth), h = Math.max(1, this.clientHeight);
    this._renderer.setPixelRatio(Math.min(2, globalThis.devicePixelRatio || 1));
    this._renderer.setSize(w, h, false);
    this._camera.aspect = w / h;
    if (this.rig) this.rig.frame(this._camera);
    this._camera.updateProjectionMatrix();
    this.render();
  }

  /** Draws the avatar now (frames are drawn automatically; call after changing the rig yourself). */
  render() {
    if (this._renderer && this._scene) this._renderer.render(this._scene, this._camera);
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
      if (request === this._avatarRequest) this._fail(err.code ?? 'AVATAR', err.message);
      throw err;
    }
    if (request !== this._avatarRequest) {
      rig.dispose();
      return { supported: [...rig.supported], missing: [...rig.missing], superseded: true };
    }
    if (this.rig) { this._scene?.remove(this.rig.object3d); this.rig.dispose(); }
    this.rig = rig;
    this._scene?.add(rig.object3d);
    this._fit();
    const detail = { supported: [...rig.supported], missing: [...rig.missing] };
    this.dispatchEvent(new CustomEvent('avatarload', { detail, bubbles: true, composed: true }));
    return detail;
  }

  /** The avatar's glTF bytes (for the exporter), as the rig read them. */
  async avatarBytes() {
    if (!this.rig?.sourceBytes) throw new Error('aumotion: no avatar is loaded');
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
    // One start at a time: a double click must not open two streams (the first would never stop).
    this._cameraStart ??= this._openCamera().finally(() => { this._cameraStart = null; });
    return this._cameraStart;
  }

  async _openCamera() {
    if (this.stream) return;
    if (!this.pipeline) throw this._fail('MODELS', 'The camera cannot start: the face models did not load (see the message above, then reload the page).');
    if (!navigator.mediaDevices?.getUserMedia) {
      throw this._fail('NO_CAMERA', 'This browser gives no camera access here (getUserMedia needs a secure https:// or localhost page).');
    }
    const gen = ++this._liveGen;
    let stream;
    try {
      stream = await navigator.mediaDevices.getUserMedia({ video: { width: { ideal: 640 }, height: { ideal: 480 }, facingMode: 'user' }, audio: false });
    } catch (err) {
      const why = err.name === 'NotAllowedError' ? 'permission to use the camera was denied' : err.name === 'NotFoundError' || err.name === 'OverconstrainedError' ? 'no camera was found' : err.name === 'NotReadableError' ? 'the camera is in use by another application' : err.message;
      throw this._fail(err.name === 'NotAllowedError' ? 'CAMERA_DENIED' : 'NO_CAMERA', `The camera could not start: ${why}.`);
    }
    if (gen !== this._liveGen) { // stopCamera() was called while the browser was asking
      for (const track of stream.getTracks()) track.stop();
      return;
    }
    this.stream = stream;
    this._hideMessage();
    this.video.srcObject = stream;
    await this.video.play();
    if (!this.pipeline.videoRunning) this.pipeline.reset(); // a video in progress keeps its tracker state
    this._gaps.reset();
    this._scheduleLive(gen);
  }

  stopCamera() {
    this._liveGen++; // ends the live loop; a frame still in flight is dropped when it returns
    if (this._liveCallback != null) this.video.cancelVideoFrameCallback?.(this._liveCallback);
    this._liveCallback = null;
    for (const track of this.stream?.getTracks() ?? []) track.stop();
    this.stream = null;
    this.video.srcObject = null;
  }

  _scheduleLive(gen) {
    if (!this.stream || gen !== this._liveGen) return;
    if (this.video.requestVideoFrameCallback) this._liveCallback = this.video.requestVideoFrameCallback((now) => this._liveFrame(gen, now));
    else requestAnimationFrame((now) => this._liveFrame(gen, now));
  }

  async _liveFrame(gen, timeMs) {
    // One frame in flight at most: a new camera frame while the worker is busy is skipped, so the
    // avatar lags by at most one frame instead of queuing.
    if (gen === this._liveGen && this.pipeline && !this.pipeline.busy && !this.pipeline.videoRunning && this.video.readyState >= 2) {
      try {
        const result = await this.pipeline.process(this.video, timeMs);
        if (gen === this._liveGen) this._showLive(result, timeMs);
      } catch (err) {
        if (gen === this._liveGen) this._fail('PIPELINE', err.message);
      }
    }
    this._scheduleLive(gen);
  }

  _showLive(result, timeMs) {
    if (this.calibration.calibrating && result.aus) this.calibration.addSample(result.aus);
    const aus = this.calibration.apply(result.aus);
    const shown = this._gaps.next(timeMs / 1000, result.face ? aus : null, result.pose?.quaternion ?? null);
    this._applyFilled(shown); // in the subject's frame: the rig mirrors when asked

    this._emitFrame(result, aus);
  }

  _applyFilled({ aus, quaternion }) {
    this._filledPose.quaternion = quaternion;
    this.applyPose(aus, this._filledPose);
  }

  _emitFrame(result, aus, source = 'camera') {
    const detail = trackFrameJSON(result.index, { ...result, pose: result.pose ?? { ok: false }, aus });
    detail.source = source;
    detail.mode = result.mode;
    detail.ms = result.ms;
    detail.width = result.width;
    detail.height = result.height;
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
    if (!n) throw this._fail('CALIBRATION', 'Calibration needs your face in view for about a second; no face was seen.');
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
   * @param {{ onProgress?: (p: { done: number, total: number, fps: number, latest: import('./aumotionWorkerClient.js').WorkerFrame|null }) => void, signal?: AbortSignal }} [opts]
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
      throw this._fail(err.code ?? 'VIDEO', err.message);
    }
    this.pipeline.reset();
    this._gaps.reset();
    if (result.cancelled) return result;
    this.recording = { ...result, filled: this._fillRecording(result) };
    if (!result.curves.face.some(Boolean)) this._fail('NO_FACE', `No face was found in any of the ${result.frames} frames of this video.`);
    return result;
  }

  _fillRecording({ curves, frames, source }) {
    // The same gap rule as the .glb export (faceGaps.js): a frame without AUs or without a solved
    // pose holds, then eases, that part.
    const light = [];
    for (let i = 0; i < frames; i++) {
      const face = curves.face[i] === 1;
      light.push({ time: curves.time[i] / 1000, face: face || curves.pose[i] === 1, aus: face ? curves.aus.subarray(i * AU_COUNT, (i + 1) * AU_COUNT) : null, pose: curves.pose[i] ? { quaternion: curves.quaternion.subarray(i * 4, i * 4 + 4) } : null });
    }
    return fillFaceGaps(light, { fps: source.fps });
  }

  /**
   * Shows recorded frame `i` of the last video on the avatar (for playback in sync with a <video>).
   * @param {number} i
   */
  showRecordedFrame(i) {
    const f = this.recording?.filled;
    if (!f || !f.aus.length) return;
    const k = Math.max(0, Math.min(f.aus.length - 1, i));
    this._applyFilled({ aus: f.aus[k], quaternion: f.quaternions[k] });
  }

  /**
   * The recorded frame index at `timeMs` of the last video (nearest frame start at or before it).
   * @param {number} timeMs
   * @returns {number}
   */
  recordedFrameAt(timeMs) {
    const t = this.recording?.curves.time;
    if (!t?.length) return -1;
    let lo = 0, hi = t.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (t[mid] <= timeMs + 0.5) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  /**
   * A download of the last processed video: 'glb' (the avatar with its animation; plain glTF that
   * every tool opens, or `{ compress: 'meshopt' }`), 'json' (the `aumotion track` document) or 'csv'.
   * Resolves a Blob.
   * @param {'glb'|'json'|'csv'} format
   * @param {{ compress?: 'none'|'meshopt' }} [options]
   * @returns {Promise<Blob>}
   */
  async download(format, { compress = 'none' } = {}) {
    if (!this.recording) throw this._fail('NO_VIDEO', 'Process a video first.');
    if (format === 'glb') return this.pipeline.download('glb', { avatar: await this.avatarBytes(), mirror: this.mirror, compress });
    return this.pipeline.download(format);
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
    const err = Object.assign(new Error(message), { code });
    this.dispatchEvent(new CustomEvent('error', { detail: { code, message }, bubbles: true, composed: true }));
    return err;
  }

  _hideMessage() {
    if (this._renderer !== null) this._message.hidden = true; // "no WebGL" stays: it does not go away
  }

  dispose() {
    this.stopCamera();
    this._resize?.disconnect();
    this.pipeline?.dispose();
    this.pipeline = null;
    this.rig?.dispose();
    this.rig = null;
    this._renderer?.dispose();
    this._connected = false;
  }
}

function loadCalibration() {
  try {
    return AuCalibration.fromJSON(JSON.parse(globalThis.localStorage?.getItem(CALIBRATION_KEY) ?? 'null'));
  } catch {
    return new AuCalibration();
  }
}

function saveCalibration(cal) {
  try {
    globalThis.localStorage?.setItem(CALIBRATION_KEY, JSON.stringify(cal));
  } catch {
    // storage full or blocked (private mode): the calibration still applies for this session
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
