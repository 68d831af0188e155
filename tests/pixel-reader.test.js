// PixelReader.readFrame (web/src/pixelReader.js): the page's video path copies each decoded frame
// with VideoFrame.copyTo(..., { format: 'RGBA' }) instead of drawing it into a canvas and reading
// it back. Both must give the same bytes (headless Chromium, WebCodecs via mediabunny).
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

test('readFrame (copyTo RGBA) gives the bytes a canvas draw + getImageData gives', { skip: SKIP_CHROMIUM || SKIP_SHARED }, async () => {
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
    const r = await page.evaluate(() => window.compare('/clip.mp4'));
    assert.deepEqual(errors, []);
    assert.ok(r.frames.length >= 3, `${r.frames.length} frames compared`);
    for (const f of r.frames) {
      assert.equal(f.length, r.width * r.height * 4);
      assert.ok(f.copied, 'the frame went through copyTo, not the canvas fallback');
      assert.equal(f.differ, 0, `${f.differ} of ${f.length} bytes differ between copyTo and the canvas`);
    }
  } finally {
    await browser.close();
    server.close();
  }
});
