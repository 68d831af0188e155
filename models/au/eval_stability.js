#!/usr/bin/env node
// Stability of the shipped JS pipeline (tracker -> crop -> int8 AU model -> 1€ filter) on the
// validation clips, against the teacher's labels: loss, and frame-to-frame change (Σ|Δ| over AUs)
// on all frames and on still stretches. Writes models/au24.stability.json.
//
//   python3 models/au/export_val_labels.py && node models/au/eval_stability.js
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { createAumotion } from '../../web/src/pipeline.js';
import { AuSmoother, DEFAULT_SMOOTHING } from '../../web/src/auFilter.js';
import { decodeFrames, probe } from '../../web/src/node/ffmpegSource.js';

const ROOT = join(fileURLToPath(new URL('.', import.meta.url)), '..', '..');
const VIDEOS = join(ROOT, '..', 'shared', 'data', 'videos');
const SETTINGS = [null, DEFAULT_SMOOTHING, { minCutoff: 1.5, beta: 1.5 }, { minCutoff: 0.5, beta: 3.0 }, { minCutoff: 0.3, beta: 3.0 }, { minCutoff: 0.4, beta: 2.0 }, { minCutoff: 0.15, beta: 4.0 }, { minCutoff: 0.2, beta: 3.0 }];

async function rawSequence(pipeline, clip) {
  pipeline.reset();
  const path = join(VIDEOS, `${clip}.mp4`);
  const info = probe(path);
  const seq = [];
  for await (const f of decodeFrames(path, info)) {
    const r = await pipeline.process(f.data, f.width, f.height, f.time);
    seq.push(r.face && r.aus ? Float32Array.from(r.aus) : null);
  }
  return { seq, fps: info.fps };
}

function smooth(seq, fps, setting) {
  if (!setting) return seq;
  const s = new AuSmoother(setting);
  return seq.map((a, i) => {
    if (!a) { s.reset(); return null; }
    return Float32Array.from(s.filter(a, (i * 1000) / fps)); // ms
  });
}

const sumAbsDiff = (a, b) => a.reduce((acc, v, k) => acc + Math.abs(v - b[k]), 0);

function measure(pred, teacher) {
  let loss = 0, n = 0;
  const all = [], allT = [], still = [], stillT = [];
  for (let i = 0; i < pred.length; i++) {
    const t = teacher[i], p = pred[i];
    if (t && p) { loss += p.reduce((acc, v, k) => acc + (v - t[k]) ** 2, 0); n++; }
    if (i === 0 || !t || !p || !teacher[i - 1] || !pred[i - 1]) continue;
    const dp = sumAbsDiff(p, pred[i - 1]), dt = sumAbsDiff(t, teacher[i - 1]);
    all.push(dp); allT.push(dt);
    if (dt < 0.05) { still.push(dp); stillT.push(dt); }
  }
  const mean = (xs) => (xs.length ? xs.reduce((a, b) => a + b, 0) / xs.length : null);
  return { frames: n, loss: loss / n, jitter: mean(all), teacherJitter: mean(allT), stillPairs: still.length, still: mean(still), teacherStill: mean(stillT) };
}

async function main() {
  const labels = JSON.parse(readFileSync(join(ROOT, '.cache', 'au', 'val_clip_labels.json'), 'utf8'));
  // smoothing: false here, so the raw sequence is measured and every setting is applied offline
  // through the very AuSmoother class the pipeline uses.
  const pipeline = await createAumotion({ au: { threads: 1 }, smoothing: false });
  const results = SETTINGS.map((s) => ({ smoothing: s ?? 'none', clips: [] }));
  for (const clip of Object.keys(labels).sort()) {
    const { seq, fps } = await rawSequence(pipeline, clip);
    const teacher = seq.map((_, i) => labels[clip][i] ?? null);
    SETTINGS.forEach((s, k) => results[k].clips.push({ clip, ...measure(smooth(seq, fps, s), teacher) }));
    process.stderr.write(`${clip} done\n`);
  }
  for (const r of results) {
    // Pool clips: still-pair means weighted by their still pairs, the others by frames.
    const w = (key) => {
      const weight = (c) => (key === 'still' || key === 'teacherStill' ? c.stillPairs : c.frames);
      const cs = r.clips.filter((c) => c[key] !== null);
      return cs.reduce((a, c) => a + c[key] * weight(c), 0) / cs.reduce((a, c) => a + weight(c), 0);
    };
    r.overall = { loss: w('loss'), jitter: w('jitter'), teacherJitter: w('teacherJitter'), still: w('still'), teacherStill: w('teacherStill') };
  }
  writeFileSync(join(ROOT, 'models', 'au24.stability.json'), JSON.stringify({ default: DEFAULT_SMOOTHING, results }, null, 1) + '\n');
  for (const r of results) console.log(JSON.stringify(r.smoothing), JSON.stringify(r.overall));
}

main();
