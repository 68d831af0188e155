// Median time of one AU-model run in onnxruntime-web (wasm backend, 1 thread, the runtime's setting),
// Node, for each ONNX file given: what models/au/time_arch.py compares architectures with.
//
//   node models/au/time_onnx_web.mjs a.onnx b.onnx ...   -> one JSON line per file
//
// The input is a seeded pseudo-random crop in [0, 1]; the files are timed in turn, `rounds` times
// over, so slow drifts of the machine's load hit all of them alike.
import * as ort from 'onnxruntime-web/wasm';
import { readFileSync } from 'node:fs';

ort.env.wasm.numThreads = 1;
const files = process.argv.slice(2);
if (!files.length) {
  console.error('usage: node models/au/time_onnx_web.mjs model.onnx [...]');
  process.exit(2);
}
const rounds = 5, runs = 100;
let state = 12345;
const sessions = [];
for (const file of files) {
  const session = await ort.InferenceSession.create(readFileSync(file), { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
  const shape = session.inputMetadata?.[0]?.shape ?? [1, 3, 96, 96];
  const x = new Float32Array(shape.reduce((a, b) => a * b, 1)).map(() => ((state = (state * 1103515245 + 12345) % 2 ** 31) >> 16) / 32768);
  const feeds = { [session.inputNames[0]]: new ort.Tensor('float32', x, shape) };
  for (let i = 0; i < 50; i++) await session.run(feeds);
  sessions.push({ file, session, feeds, times: [] });
}
for (let r = 0; r < rounds; r++) {
  for (const s of sessions) {
    for (let i = 0; i < runs; i++) {
      const t = performance.now();
      await s.session.run(s.feeds);
      s.times.push(performance.now() - t);
    }
  }
}
for (const s of sessions) {
  const t = s.times.sort((a, b) => a - b);
  console.log(JSON.stringify({ file: s.file, median_ms: +t[t.length >> 1].toFixed(4), p10_ms: +t[Math.floor(t.length / 10)].toFixed(4), runs: t.length }));
}
