#!/usr/bin/env node
// Neutral partners of synthetic train renders, for the neutral-reference probe
// (models/au/neutral_reference_probe.py, which runs this): the same identity, skin, hair, light, camera,
// background and degradation as the render, every expression and nuisance shape off, the head pose and
// gaze drawn again near the render's (a calibration frame is another moment of the same session), a new
// sensor-noise seed. Not part of the data build.
//
//   node models/au/synth/render_neutral_partners.mjs SRC OUT ROWS.json
//     SRC: a render set (samples.jsonl); ROWS.json: the samples.jsonl rows to pair (e.g. the kept ones)
//     -> OUT/images/<i>.jpg, OUT/samples.jsonl (each line the partner's spec, its source row and drawn eyes)
import { appendFileSync, existsSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { openRenderer } from './render_synth.js';
import { rng } from './random.js';

const POSE_SD = { yaw: 4, pitch: 3, roll: 2 }; // degrees between the render and its neutral partner
const GAZE_SD = { yaw: 4, pitch: 3 };

const normal = (r, sd) => sd * Math.sqrt(-2 * Math.log(1 - r())) * Math.cos(2 * Math.PI * r());

/** The render's spec with only its identity targets kept, pose and gaze re-drawn from a seed of its row. */
export function neutralPartnerOf(spec, row) {
  const r = rng(777 + spec.i * 31);
  const weights = Object.fromEntries(Object.entries(spec.weights).filter(([k]) => k.startsWith('id:')));
  const pose = Object.fromEntries(Object.entries(POSE_SD).map(([k, sd]) => [k, spec.pose[k] + normal(r, sd)]));
  const gaze = Object.fromEntries(Object.entries(GAZE_SD).map(([k, sd]) => [k, spec.gaze[k] * 0.5 + normal(r, sd)]));
  const { eyes, ...rest } = spec;
  return { ...rest, row, pose, gaze, weights, labels: new Array(spec.labels.length).fill(0),
    post: { ...spec.post, noiseSeed: spec.post.noiseSeed + 1 } };
}

async function main() {
  const [src, out, rowsFile] = process.argv.slice(2);
  if (!src || !out || !rowsFile) {
    console.error('usage: node models/au/synth/render_neutral_partners.mjs SRC OUT ROWS.json');
    process.exit(2);
  }
  const samples = readFileSync(join(src, 'samples.jsonl'), 'utf8').split('\n').filter(Boolean).map((l) => JSON.parse(l));
  const rows = JSON.parse(readFileSync(rowsFile, 'utf8'));
  mkdirSync(join(out, 'images'), { recursive: true });
  // a stopped run goes on where it was: samples.jsonl holds the partners written so far
  const index = join(out, 'samples.jsonl');
  const written = new Set(existsSync(index) ? readFileSync(index, 'utf8').split('\n').filter(Boolean).map((l) => JSON.parse(l).row) : []);
  const { render, close } = await openRenderer();
  const t0 = Date.now();
  let lines = [], done = 0;
  try {
    for (const row of rows.filter((k) => !written.has(k))) {
      const spec = neutralPartnerOf(samples[row], row);
      const r = await render(spec);
      writeFileSync(join(out, 'images', `${String(spec.i).padStart(6, '0')}.jpg`), Buffer.from(r.jpeg.split(',')[1], 'base64'));
      lines.push(JSON.stringify({ ...spec, eyes: r.eyes }));
      if (lines.length === 200) { appendFileSync(index, lines.join('\n') + '\n'); lines = []; }
      if (++done % 500 === 0) console.log(`${done}/${rows.length}  ${(done / ((Date.now() - t0) / 1000)).toFixed(1)} img/s`);
    }
    if (lines.length) appendFileSync(index, lines.join('\n') + '\n');
  } finally {
    await close();
  }
  console.log(`${done} neutral partners -> ${out}`);
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  main().catch((err) => { console.error(`render_neutral_partners: ${err.stack ?? err}`); process.exit(1); });
}
