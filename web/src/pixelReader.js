// RGBA bytes from anything a canvas can draw (VideoFrame, ImageBitmap, <video>, <img>, a mediabunny
// VideoSample via its draw()), through one reused 2D canvas: an OffscreenCanvas in a worker, or a
// <canvas> where OffscreenCanvas is missing.
import { AumotionError } from './aumotionError.js';
export class PixelReader {
  constructor() {
    this._ctx = null;
    this._frame = null; // { data, width, height }: the reused buffer of readFrame()
    this._copyToFails = false;
  }

  /**
   * RGBA bytes of a decoded video frame (a VideoFrame, or a mediabunny VideoSample) at `width` x
   * `height` (valid until the next call). The browser converts it straight into a reused buffer
   * (copyTo with format 'RGBA'): in headless Chromium 0.4 ms for a 512x512 frame against 1.9 ms to
   * draw it and read it back, the same bytes. Frames that need scaling, rotation or flipping, and
   * browsers whose copyTo cannot convert, go through the canvas (read()).
   * @returns {Promise<{ data: Uint8Array|Uint8ClampedArray, width: number, height: number }>}
   */
  async readFrame(frame, width, height) {
    const bytes = width * height * 4;
    const plain = !frame.rotation && !frame.flip && typeof frame.copyTo === 'function';
    if (plain && !this._copyToFails) {
      try {
        if (frame.allocationSize({ format: 'RGBA' }) === bytes) {
          if (this._frame?.data.length !== bytes) this._frame = { data: new Uint8Array(bytes), width, height };
          await frame.copyTo(this._frame.data, { format: 'RGBA', colorSpace: 'srgb' });
          this._frame.width = width;
          this._frame.height = height;
          return this._frame;
        }
      } catch {
        this._copyToFails = true; // no RGBA conversion here (older WebCodecs): the canvas from now on
      }
    }
    return this.read(frame, width, height);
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
