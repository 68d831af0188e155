// The 3D view of an avatar: a three.js WebGLRenderer on a canvas, a scene with a fixed light rig
// and a camera framed on the avatar, refitted whenever the host element is resized. Draws only
// when asked (render()); the element calls it after each pose.
//
//   const view = new AvatarView(canvas, { host: element, onContextLost: () => warn() });  // throws NO_WEBGL
//   view.setRig(rig);  // shows rig.object3d, framed
//   view.render();
import { AmbientLight, DirectionalLight, HemisphereLight, PerspectiveCamera, Scene, SRGBColorSpace, WebGLRenderer } from 'three';
import { AumotionError } from './aumotionError.js';

export class AvatarView {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {{ host?: HTMLElement, onContextLost?: () => void }} [opts] `host`: the element whose
   *   size the view fills (default: the canvas); `onContextLost`: the WebGL context was lost (the
   *   browser restores it later)
   * @throws {AumotionError} NO_WEBGL when WebGL is unavailable or disabled
   */
  constructor(canvas, { host = canvas, onContextLost } = {}) {
    try {
      this.renderer = new WebGLRenderer({ canvas, antialias: true, alpha: true, powerPreference: 'low-power' });
    } catch (err) {
      throw new AumotionError('NO_WEBGL', 'WebGL is unavailable or disabled', { cause: err });
    }
    this.renderer.outputColorSpace = SRGBColorSpace;
    this.scene = new Scene();
    this.scene.add(new HemisphereLight(0xffffff, 0x404050, 1.6), new AmbientLight(0xffffff, 0.3));
    const key = new DirectionalLight(0xffffff, 2.2);
    key.position.set(0.5, 0.8, 1.5);
    this.scene.add(key);
    this.camera = new PerspectiveCamera(25, 1, 0.01, 100);
    /** The AvatarRig shown (null: none). */
    this.rig = null;
    this._canvas = canvas;
    this._host = host;
    this._onContextLost = (e) => { e.preventDefault(); onContextLost?.(); };
    canvas.addEventListener('webglcontextlost', this._onContextLost);
    this._resize = new ResizeObserver(() => this.fit());
    this._resize.observe(host);
  }

  /**
   * Shows `rig` (an AvatarRig, or null) instead of the one shown, framed. The caller owns the rigs
   * (disposes them).
   */
  setRig(rig) {
    if (this.rig) this.scene.remove(this.rig.object3d);
    this.rig = rig;
    if (rig) this.scene.add(rig.object3d);
    this.fit();
  }

  /** Sizes the drawing buffer to the host, frames the camera on the rig and draws. */
  fit() {
    const w = Math.max(1, this._host.clientWidth), h = Math.max(1, this._host.clientHeight);
    this.renderer.setPixelRatio(Math.min(2, globalThis.devicePixelRatio || 1));
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    if (this.rig) this.rig.frame(this.camera);
    this.camera.updateProjectionMatrix();
    this.render();
  }

  /** Draws the scene now. */
  render() {
    this.renderer.render(this.scene, this.camera);
  }

  /** Stops following the host's size and frees the renderer (the rig is the caller's). */
  dispose() {
    this._resize.disconnect();
    this._canvas.removeEventListener('webglcontextlost', this._onContextLost);
    this.renderer.dispose();
    this.rig = null;
  }
}
