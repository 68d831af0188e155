#!/usr/bin/env node
// `npm run soak [frames]`: runs the tracker over many frames (default 100,000; a face moving back and
// forth, and every 500th frame blank so detection and re-acquisition are exercised) and reports
// JS heap and WASM memory along the way. Memory must stay flat: nothing is allocated per frame.
import { createFaceTracker } from '../../web/src/faceTracker.js';
import { loadCore } from '../../web/src/core.js';
import { samplePhoto, warpFrame } from '../helpers/fixtures.js';

const total = Number(process.argv[2] ?? 100000);
const W = 320, H = 240;
const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
const core = await loadCore();
const img = samplePhoto(6);
const f0 = tracker.process(img.data, img.width, img.height);
const s = f0.box[2] / 90, cx = f0.box[0] + f0.box[2] / 2, cy = f0.box[1] + f0.box[3] / 2;
const frames = Array.from({ length: 8 }, (_, i) => warpFrame(img, { a: s, b: 0, tx: cx - s * (W / 2 + 3 * i), ty: cy - s * H / 2 }, W, H));
const blank = new Uint8Array(W * H * 4).fill(90);
tracker.reset();
const samples = [];
let faces = 0;
const t0 = performance.now();
for (let i = 0; i < total; i++) {
  const k = i % 14;
  const frame = i % 500 === 499 ? blank : frames[k < 8 ? k : 14 - k];
  if (tracker.process(frame, W, H, i).face) faces++;
  if (i % (total / 20) === 0 || i === total - 1) {
    global.gc?.();
    samples.push({ frame: i, heapMB: +(process.memoryUsage().heapUsed / 2 ** 20).toFixed(2), wasmMB: +(core.HEAPU8.length / 2 ** 20).toFixed(2) });
  }
}
const secs = (performance.now() - t0) / 1000;
const heap = samples.slice(1).map((x) => x.heapMB);
console.log(JSON.stringify({ frames: total, facesFound: faces, seconds: +secs.toFixed(1), msPerFrame: +((secs * 1000) / total).toFixed(3),
  heapMB: { first: samples[1]?.heapMB, min: Math.min(...heap), max: Math.max(...heap), last: samples.at(-1).heapMB },
  wasmMB: { first: samples[0].wasmMB, last: samples.at(-1).wasmMB }, samples }, null, 1));
