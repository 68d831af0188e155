// Times the face detector in headless Chromium, one onnxruntime-web thread, on 640x480 frames:
// a frame with a large upright face, the same with refinement off, small faces (the best refined), a face-free frame,
// and the core's Haar cascade path (reset + process: detect + fit) on the same face frame.
// Writes models/face_detector.timing.json (read by models/detector/model_card.py).
//
//   node models/detector/time_chromium.mjs [runs=200]
import { readFileSync, writeFileSync } from 'node:fs';
import { loadavg, cpus } from 'node:os';
import { join } from 'node:path';
import { IMPORT_MAP, serveRepo, launchChromium } from '../../tests/helpers/browser.js';
import { ROOT, samplePhoto, warpFrame } from '../../tests/helpers/fixtures.js';

const RUNS = Number(process.argv[2] ?? 200);
const REF = JSON.parse(readFileSync(join(ROOT, 'models', 'detector', 'sample_faces.json'), 'utf8'));
const f = Object.values(REF.images)[2].faces[0];
const face = warpFrame(samplePhoto(3), { a: 1, b: 0, tx: f.box[0] + f.box[2] / 2 - 320, ty: f.box[1] + f.box[3] / 2 - 240 }, 640, 480);
// a group photo scaled into 640x480 (faces ~15 % of the height: each best detection is refined)
const group = warpFrame(samplePhoto(6), { a: 3, b: 0, tx: 0, ty: 0 }, 640, 480);
const noise = new Uint8Array(640 * 480 * 4).map((_, i) => ((i & 3) === 3 ? 255 : Math.imul(i, 2654435761) >>> 24));
const html = `<!doctype html><script type="importmap">${JSON.stringify(IMPORT_MAP)}</script><script type="module">
import { createFaceDetector } from '/web/src/faceDetector.js';
import { createFaceTracker } from '/web/src/faceTracker.js';
const q = (a, p) => a.slice().sort((x, y) => x - y)[Math.floor(p * (a.length - 1))];
const summary = (t) => ({ p10: q(t, 0.1), p25: q(t, 0.25), median: q(t, 0.5), p90: q(t, 0.9), n: t.length });
window.run = async (px, refine, n) => {
  const det = await createFaceDetector({ threads: 1 }); det.refine = refine; px = new Uint8Array(px);
  let faces = 0; for (let i = 0; i < 20; i++) faces = (await det.detect(px, 640, 480)).length;
  const t = [], inf = [], ref = [];
  for (let i = 0; i < n; i++) { const t0 = performance.now(); await det.detect(px, 640, 480); t.push(performance.now() - t0); inf.push(det.lastMs.infer); ref.push(det.lastMs.refine); }
  await det.dispose();
  return { faces, total: summary(t), infer: summary(inf), refine: summary(ref) };
};
window.haar = async (px, n) => {
  const tr = await createFaceTracker(); px = new Uint8Array(px);
  const t = []; let face = false;
  for (let i = 0; i < n + 5; i++) { tr.reset(); const t0 = performance.now(); face = tr.process(px, 640, 480).face; if (i >= 5) t.push(performance.now() - t0); }
  tr.dispose();
  return { face, total: summary(t) };
};
window.ready = true;
</script>`;
const server = await serveRepo({ '/detector-timing.html': { body: Buffer.from(html), type: 'text/html' } });
const browser = await launchChromium();
try {
  const page = await browser.newPage();
  await page.goto(server.url('/detector-timing.html'));
  await page.waitForFunction(() => window.ready === true);
  const out = { frame: '640x480', threads: 1, load: loadavg(), cores: cpus().length, at: new Date().toISOString() };
  out.face = await page.evaluate(([px, n]) => window.run(px, true, n), [Array.from(face), RUNS]);
  out.faceNoRefine = await page.evaluate(([px, n]) => window.run(px, false, n), [Array.from(face), RUNS]);
  out.smallFaces = await page.evaluate(([px, n]) => window.run(px, true, n), [Array.from(group), RUNS]);
  out.noFace = await page.evaluate(([px, n]) => window.run(px, true, n), [Array.from(noise), RUNS]);
  out.haarDetectAndFit = await page.evaluate(([px, n]) => window.haar(px, n), [Array.from(face), Math.min(RUNS, 40)]);
  out.loadAfter = loadavg();
  writeFileSync(join(ROOT, 'models', 'face_detector.timing.json'), JSON.stringify(out, null, 1));
  console.log(JSON.stringify(out));
} finally {
  await browser.close();
  server.close();
}
