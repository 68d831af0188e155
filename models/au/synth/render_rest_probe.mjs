#!/usr/bin/env node
// Renders the validation identities' neutral frames (frame 0 of every one-AU ramp) with ARKit
// targets added at rest, one directory per offset set, to see what the teacher reads on a re-based neutral
// (models/au/teacher_on_synth.py --rest-dirs, models/au/DATASET.md). Not part of the data build.
//
//   node models/au/synth/render_rest_probe.mjs OUT 'none={}' 'browDown1={"browDownLeft":1,"browDownRight":1}' ...
//     -> OUT/<name>/<i>.jpg
import { mkdirSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { VAL_IDENTITIES, openRenderer, valSpecs } from './render_synth.js';

const [out, ...sets] = process.argv.slice(2);
if (!out || !sets.length) {
  console.error("usage: node models/au/synth/render_rest_probe.mjs OUT NAME='{\"target\": offset, ...}' ...");
  process.exit(2);
}
const { render, targets, close } = await openRenderer();
try {
  const neutral = valSpecs(VAL_IDENTITIES, targets).filter((s) => s.frame === 0);
  for (const set of sets) {
    const eq = set.indexOf('=');
    const name = set.slice(0, eq), rest = JSON.parse(set.slice(eq + 1));
    const dir = join(out, name);
    mkdirSync(dir, { recursive: true });
    for (const spec of neutral) {
      const weights = { ...spec.weights };
      for (const [target, w] of Object.entries(rest)) weights[target] = (weights[target] ?? 0) + w;
      const r = await render({ ...spec, weights });
      writeFileSync(join(dir, `${String(spec.i).padStart(6, '0')}.jpg`), Buffer.from(r.jpeg.split(',')[1], 'base64'));
    }
    console.log(`${name}: ${neutral.length} neutral renders -> ${dir}`);
  }
} finally {
  await close();
}
