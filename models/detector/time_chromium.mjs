// Times the face detector in headless Chromium, one onnxruntime-web thread, on 640x480 frames:
// a frame with a large upright face, the same with refinement off, a webcam-sized face as re-acquisition detects
// it (deferRefine: not refined) and as a first frame (refined up front), small faces (the same two ways), a face-free frame,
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
// the same face at 0.75 (~30 % of the height, ~41 input px: a webcam user's; it needs refining)
const webcam = warpFrame(samplePhoto(3), { a: 1 / 0.75, b: 0, tx: f.box[0] + f.box[2] / 2 - 320 / 0.75, ty: f.box[1] + f.box[3] / 2 - 240 / 0.75 }, 640, 480);
// a group photo scaled into 640x480 (faces ~15 % of the height: each best detection is refined)
const group = warpFrame(samplePhoto(6), { a: 3, b: 0, tx: 0, ty: 0 }, 640, 480);
const noise = new Uint8Array(640 * 480 * 4).map((_, i) => ((i & 3) === 3 ? 255 : Math.imul(i, 2654435761) >>> 24));
const html = `<!doctype html><script type="importmap">${JSON.stringify(IMPORT_MAP)}</script><script type="module">
import { createFaceDetector } from '/web/src/faceDetector.js';
import { createFaceTracker } from '/web/src/faceTracker.js';
const q = (a, p) => a.slice().sort((x, y) => x - y)[Math.floor(p * (a.length - 1))];
const summary = (t) => ({ p10: q(t, 0.1), p25: q(t, 0.25), median: q(t, 0.5), p90: q(t, 0.9), n: t.length });
// The cases are timed in alternating blocks of 10 detections (every case once per round), so a burst of
// load on this shared machine lands on all of them alike and their medians compare within a run.
const cases = {};
window.setup = async (name, px, refine, deferRefine = false) => {
  const det = await createFaceDetector({ threads: 1 }); det.refine = refine; px = new Uint8Array(px);
  let faces = 0, refined = false; for (let i = 0; i < 20; i++) { const d = await det.detect(px, 640, 480, { deferRefine }); faces = d.length; refined = d[0]?.refined ?? false; }
  cases[name] = { det, px, deferRefine, faces, refined, t: [], inf: [], ref: [] };
};
window.round = async (n) => {
  for (const c of Object.values(cases)) {
    for (let i = 0; i < 2; i++) await c.det.detect(c.px, 640, 480, { deferRefine: c.deferRefine }); // not timed: the switch between cases
    for (let i = 0; i < n; i++) { const t0 = performance.now(); await c.det.detect(c.px, 640, 480, { deferRefine: c.deferRefine }); c.t.push(performance.now() - t0); c.inf.push(c.det.lastMs.infer); c.ref.push(c.det.lastMs.refine); }
  }
};
window.results = async () => {
  const out = {};
  for (const [name, c] of Object.entries(cases)) {
    await c.det.dispose();
    out[name] = { faces: c.faces, refined: c.refined, total: summary(c.t), infer: summary(c.inf), refine: summary(c.ref) };
  }
  return out;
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
  const setups = [['face', face, true], ['faceNoRefine', face, false], ['webcamFace', webcam, true, true],
    ['webcamFaceRefined', webcam, true], ['smallFaces', group, true], ['smallFacesDeferred', group, true, true], ['noFace', noise, true, true]];
  for (const [name, px, refine, defer] of setups) await page.evaluate(([n, p, r, d]) => window.setup(n, p, r, d), [name, Array.from(px), refine, defer ?? false]);
  for (let r = 0; r < Math.ceil(RUNS / 10); r++) await page.evaluate((n) => window.round(n), 10);
  Object.assign(out, await page.evaluate(() => window.results()));
  out.haarDetectAndFit = await page.evaluate(([px, n]) => window.haar(px, n), [Array.from(face), Math.min(RUNS, 40)]);
  out.loadAfter = loadavg();
  writeFileSync(join(ROOT, 'models', 'face_detector.timing.json'), JSON.stringify(out, null, 1));
  console.log(JSON.stringify(out));
} finally {
  await browser.close();
  server.close();
}
