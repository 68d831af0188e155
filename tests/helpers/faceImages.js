// Image helpers for the detector and tracker tests: crops, the evaluation's tight crop and "dark"
// degradation (models/detector/evaluate_detector.py), and its hit criterion. RGBA images
// { width, height, data }.
import jpeg from 'jpeg-js';

export function crop(img, x, y, w, h) {
  x = Math.max(0, Math.round(x)); y = Math.max(0, Math.round(y));
  w = Math.min(img.width - x, Math.round(w)); h = Math.min(img.height - y, Math.round(h));
  const data = new Uint8Array(w * h * 4);
  for (let j = 0; j < h; j++) data.set(img.data.subarray(((y + j) * img.width + x) * 4, ((y + j) * img.width + x + w) * 4), j * w * 4);
  return { width: w, height: h, data, x, y };
}

/** The evaluation's tight crop: landmark box + 5 % left/right/bottom, top at the brows (forehead cut). */
export function tightCrop(img, [x, y, w, h]) {
  return crop(img, x - 0.05 * w, y, w * 1.1, h * 1.05);
}

export function iou(a, b) {
  const iw = Math.max(0, Math.min(a[0] + a[2], b[0] + b[2]) - Math.max(a[0], b[0]));
  const ih = Math.max(0, Math.min(a[1] + a[3], b[1] + b[3]) - Math.max(a[1], b[1]));
  return iw * ih / (a[2] * a[3] + b[2] * b[3] - iw * ih);
}

/** The evaluation's hit (models/detector/evaluate_detector.py): IoU >= 0.3, or centre inside and size ratio 0.5-2. */
export function hits(d, g) {
  if (iou(d, g) >= 0.3) return true;
  const cx = d[0] + d[2] / 2, cy = d[1] + d[3] / 2, r = Math.sqrt((d[2] * d[3]) / (g[2] * g[3]));
  return cx >= g[0] && cx <= g[0] + g[2] && cy >= g[1] && cy <= g[1] + g[3] && r >= 0.5 && r <= 2;
}

export function lcg(seed) {
  let s = seed >>> 0;
  return () => ((s = (Math.imul(s, 1664525) + 1013904223) >>> 0) / 4294967296);
}

/** Brightness x0.35, read + shot noise, JPEG q35 (the evaluation's "dark" degradation). */
export function darken(img, seed = 1) {
  const r = lcg(seed), out = new Uint8Array(img.data.length);
  for (let i = 0; i < out.length; i += 4) {
    for (let c = 0; c < 3; c++) {
      const v = img.data[i + c] * 0.35;
      const g = Math.sqrt(-2 * Math.log(r() + 1e-12)) * Math.cos(2 * Math.PI * r());
      out[i + c] = Math.max(0, Math.min(255, Math.round(v + g * (2 + 1.2 * Math.sqrt(v)))));
    }
    out[i + 3] = 255;
  }
  const enc = jpeg.encode({ width: img.width, height: img.height, data: out }, 35);
  return { ...jpeg.decode(enc.data, { useTArray: true, formatAsRGBA: true }) };
}
