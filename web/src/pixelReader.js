// RGBA bytes from anything a canvas can draw (VideoFrame, ImageBitmap, <video>, <img>, a mediabunny
// VideoSample via its draw()), through one reused 2D canvas: an OffscreenCanvas in a worker, or a
// <canvas> where OffscreenCanvas is missing.
import { AumotionError } from './aumotionError.js';
export class PixelReader {
  constructor() {
    this._ctx = null;
  }

  /** Draws `source` at `width` x `height` and returns its ImageData (valid until the next call). */
  read(source, width, height) {
    const ctx = this._context(width, height);
    if (typeof source.draw === 'function' && !(source instanceof ImageBitmap)) source.draw(ctx, 0, 0, width, height);
    else ctx.drawImage(source, 0, 0, width, height);
    return ctx.getImageData(0, 0, width, height);
  }

  _context(width, height) {
    if (!this._ctx) {
      const canvas = typeof OffscreenCanvas !== 'undefined' ? new OffscreenCanvas(width, height) : Object.assign(document.createElement('canvas'), { width, height });
      this._ctx = canvas.getContext('2d', { willReadFrequently: true, alpha: false });
      if (!this._ctx) throw new AumotionError('INTERNAL', 'this browser cannot read video pixels (no 2D canvas)');
    }
    const c = this._ctx.canvas;
    if (c.width !== width || c.height !== height) { c.width = width; c.height = height; }
    return this._ctx;
  }
}
