// The pipeline over a long run, bounded: the whole pipeline (detector + SDM tracker + pose + AU
// model, one thread) over 5,000 frames in Node - a face moving back and forth, every 250th frame
// blank so that detection and re-acquisition run too - with the JS heap, the core's WASM memory
// and the process RSS flat after a warm-up. `npm run soak` does the same for 100,000 frames
// (tracker only). (The tracker alone over 1,500 frames: tracker.test.js; the page over a
// 10-minute video: page-media.test.js.)
import { test } from 'node:test';
import assert from 'node:assert/strict';
import v8 from 'node:v8';
import { runInNewContext } from 'node:vm';
import { createAumotion } from '../web/src/pipeline.js';
import { loadCore } from '../web/src/core.js';
import { samplePhoto, warpFrame } from './helpers/fixtures.js';

v8.setFlagsFromString('--expose_gc');
const gc = runInNewContext('gc'); // a full GC before each sample, without a command-line flag

const FRAMES = 5000, WARMUP = 1000, EVERY = 250;
const MB = (n) => +(n / 2 ** 20).toFixed(2);

test(`soak: ${FRAMES} frames through the whole pipeline, heap / WASM / RSS flat after ${WARMUP}`, { timeout: 600_000 }, async () => {
  const pipeline = await createAumotion({ au: { threads: 1 }, tracker: { options: { detectorMaxInputSide: 960 } } });
  const core = await loadCore();
  try {
    const img = samplePhoto(6);
    const f0 = await pipeline.process(img.data, img.width, img.height);
    assert.ok(f0.face);
    const W = 320, H = 240, s = f0.box[2] / 90, cx = f0.box[0] + f0.box[2] / 2, cy = f0.box[1] + f0.box[3] / 2;
    const frames = Array.from({ length: 8 }, (_, i) => warpFrame(img, { a: s, b: 0, tx: cx - s * (W / 2 + 3 * i), ty: cy - s * H / 2 }, W, H));
    const blank = new Uint8Array(W * H * 4).fill(90);
    pipeline.reset();
    const samples = [];
    let faces = 0, withAus = 0, blanks = 0, missedAfterBlank = 0, n = 0;
    const t0 = performance.now();
    for (let i = 0; i < FRAMES; i++) {
      const isBlank = i % EVERY === EVERY - 1, k = i % 14;
      const f = await pipeline.process(isBlank ? blank : frames[k < 8 ? k : 14 - k], W, H, i * 33.3);
      n++;
      if (isBlank) { blanks++; assert.equal(f.face, false, `frame ${i} is blank`); }
      if (f.face) faces++;
      if (f.aus) withAus++;
      if (!isBlank && !f.face && i % EVERY === 0) missedAfterBlank++; // the frame right after a blank
      if (i % EVERY === 0 || i === FRAMES - 1) {
        gc();
        const m = process.memoryUsage();
        samples.push({ frame: i, heap: m.heapUsed, rss: m.rss, external: m.external, wasm: core.HEAPU8.length });
      }
    }
    const secs = (performance.now() - t0) / 1000;
    const after = samples.filter((x) => x.frame >= WARMUP);
    const range = (key) => Math.max(...after.map((x) => x[key])) - Math.min(...after.map((x) => x[key]));
    // Growth: the peak of the second half against the peak of the first (the heap after a full GC
    // still saws by ~0.8 MB with a period of ~1,000 frames: comparing single samples is noise).
    const half = Math.floor(after.length / 2);
    const peak = (xs, key) => Math.max(...xs.map((x) => x[key]));
    const growth = (key) => peak(after.slice(half), key) - peak(after.slice(0, half), key);
    console.log(`# soak: ${n} frames in ${secs.toFixed(1)} s (${((secs * 1000) / n).toFixed(2)} ms/frame), face in ${faces}, AUs in ${withAus}, ${blanks} blanks; ` +
      `after frame ${WARMUP}: heap ${MB(after[0].heap)} -> ${MB(after.at(-1).heap)} MB (range ${MB(range('heap'))}, peak growth ${MB(growth('heap'))}), ` +
      `RSS ${MB(after[0].rss)} -> ${MB(after.at(-1).rss)} MB (range ${MB(range('rss'))}), WASM ${MB(after[0].wasm)} -> ${MB(after.at(-1).wasm)} MB`);
    assert.equal(faces, n - blanks, 'a face in every frame but the blanks (re-acquired on the very next frame)');
    assert.equal(missedAfterBlank, 0);
    assert.equal(withAus, faces, 'AUs on every frame with a face');
    // Flat: nothing is kept per frame. The heap bound (0.5 MB between the halves of the 1,500-4,000
    // frames after the warm-up) catches a leak of a few hundred bytes a frame (keeping one frame's 68 landmarks as a
    // Float32Array is 0.5 kB); measured noise is ~0.1 MB. RSS moves with the allocator, so it gets
    // 8 MB; the core's WASM memory must not grow at all.
    assert.ok(growth('heap') < 0.5 * 2 ** 20 && range('heap') < 2 * 2 ** 20, `JS heap after warm-up: range ${MB(range('heap'))} MB, growth ${MB(growth('heap'))} MB`);
    assert.equal(after.at(-1).wasm, after[0].wasm, 'the core\'s WASM memory did not grow');
    assert.ok(growth('external') < 2 * 2 ** 20, `external memory grew by ${MB(growth('external'))} MB`);
    assert.ok(growth('rss') < 8 * 2 ** 20, `RSS grew by ${MB(growth('rss'))} MB`);
  } finally {
    await pipeline.dispose();
  }
});
