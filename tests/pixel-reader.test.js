// PixelReader.readFrame (web/src/pixelReader.js): the page's video path copies each decoded frame
// with VideoFrame.copyTo(..., { format: 'RGBA' }) instead of drawing it into a canvas and reading
// it back. Both must give the same bytes (headless Chromium, WebCodecs via mediabunny). Where the core
// can, it takes the frame in the decoder's own layout instead (faceTracker.js loadVideoFrame): its RGBA
// must be the browser's within rounding, and the pipeline on it must see the same face.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { SHARED, SKIP_SHARED } from './helpers/fixtures.js';
import { IMPORT_MAP, SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';

const PAGE = `<!doctype html><html><head><meta charset="utf-8"><link rel="icon" href="data:,">
<script type="importmap">${JSON.stringify(IMPORT_MAP)}</script></head><body><script type="module">
import { openVideoFile } from '/web/src/videoFileSource.js';
import { PixelReader } from '/web/src/pixelReader.js';
import { createAumotion } from '/web/src/pipeline.js';
window.compareYuv = async (url) => {
  const video = await openVideoFile(await (await fetch(url)).blob());
  const viaYuv = await createAumotion({ au: { threads: 1 } }), viaRgba = await createAumotion({ au: { threads: 1 } });
  const reader = new PixelReader(), out = [];
  for await (const { sample, time } of video.frames()) {
    const rgba = (await reader.readFrame(sample, video.width, video.height)).data.slice();
    const loaded = await viaYuv.tracker.loadVideoFrame(sample, video.width, video.height);
    const ours = viaYuv.tracker.loadedRgba(video.width, video.height);
    let sum = 0, max = 0;
    for (let i = 0; i < rgba.length; i++) { const d = Math.abs(rgba[i] - ours[i]); sum += d; if (d > max) max = d; }
    const a = await viaYuv.processVideoFrame(sample, video.width, video.height, time);
    const faceA = a.face, lmA = Array.from(a.landmarks), ausA = a.aus && Array.from(a.aus);
    const b = await viaRgba.process(rgba, video.width, video.height, time);
    let lm = 0, au = 0;
    if (faceA && b.face) {
      lmA.forEach((v, k) => { lm = Math.max(lm, Math.abs(v - b.landmarks[k])); });
      ausA.forEach((v, k) => { au = Math.max(au, Math.abs(v - b.aus[k])); });
    }
    out.push({ format: sample.format, matrix: sample.colorSpace.matrix, loaded, meanDiff: sum / rgba.length, maxDiff: max, faces: [faceA, b.face], lm, au });
    sample.close();
  }
  video.close();
  await viaYuv.dispose(); await viaRgba.dispose();
  return out;
};
window.compare = async (url) => {
  const video = await openVideoFile(await (await fetch(url)).blob());
  const fast = new PixelReader(), canvas = new PixelReader(), out = [];
  let k = 0;
  for await (const { sample } of video.frames()) {
    if (k++ % 10 === 0) {
      const a = (await fast.readFrame(sample, video.width, video.height)).data.slice();
      const b = canvas.read(sample, video.width, video.height).data;
      let differ = 0;
      for (let i = 0; i < a.length; i++) differ += a[i] !== b[i];
      out.push({ length: a.length, differ, copied: !fast._copyToFails && fast._frame !== null });
    }
    sample.close();
  }
  video.close();
  return { width: video.width, height: video.height, frames: out };
};
window.ready = true;
</script></body></html>`;

/** `window[fn]('/clip.mp4')` on the test page in headless Chromium; page errors fail the test. */
async function onPage(fn) {
  const server = await serveRepo({
    '/pixel-reader.html': { body: Buffer.from(PAGE), type: 'text/html' },
    '/clip.mp4': readFileSync(join(SHARED, 'videos', 'fomm_demo_old--00.mp4')),
  });
  const browser = await launchChromium();
  try {
    const page = await browser.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await page.goto(server.url('/pixel-reader.html'));
    await page.waitForFunction(() => window.ready === true);
    const result = await page.evaluate((name) => window[name]('/clip.mp4'), fn);
    assert.deepEqual(errors, []);
    return result;
  } finally {
    await browser.close();
    server.close();
  }
}

test('readFrame (copyTo RGBA) gives the bytes a canvas draw + getImageData gives', { skip: SKIP_CHROMIUM || SKIP_SHARED }, async () => {
  const r = await onPage('compare');
  assert.ok(r.frames.length >= 3, `${r.frames.length} frames compared`);
  for (const f of r.frames) {
    assert.equal(f.length, r.width * r.height * 4);
    assert.ok(f.copied, 'the frame went through copyTo, not the canvas fallback');
    assert.equal(f.differ, 0, `${f.differ} of ${f.length} bytes differ between copyTo and the canvas`);
  }
});

test('loadVideoFrame (the decoder\'s I420 into the core) gives the browser\'s RGBA within rounding, and the pipeline sees the same face', { skip: SKIP_CHROMIUM || SKIP_SHARED }, async () => {
  const frames = await onPage('compareYuv');
  assert.ok(frames.length >= 10, `${frames.length} frames`);
  for (const [i, f] of frames.entries()) {
    assert.ok(f.loaded, `frame ${i} (${f.format}, ${f.matrix}) went to the core as YUV`);
    assert.ok(f.meanDiff < 0.5 && f.maxDiff <= 6, `frame ${i}: RGBA off the browser's by ${f.meanDiff.toFixed(3)} on average, ${f.maxDiff} at most`);
    assert.deepEqual(f.faces, [true, true], `frame ${i}: the face is tracked both ways`);
    assert.ok(f.lm < 1.5 && f.au < 0.05, `frame ${i}: landmarks ${f.lm.toFixed(3)} px, AUs ${f.au.toFixed(4)} apart`);
  }
});
