#!/usr/bin/env node
// Renders synthetic faces with exact AU labels: the synth head (build_synth_head.js) in headless
// Chromium (three.js, SwiftShader), every random choice drawn here from one seeded generator, so a
// set is reproducible from its seed and count.
//
//   node models/au/synth/render_synth.js --set train            # 38,000 renders -> .cache/au/synth/train/
//   node models/au/synth/render_synth.js --set train --count 48000 --start 38000   # 10,000 more, appended
//   node models/au/synth/render_synth.js --set val                   # one-AU ramps on held-out identities
//
// Writes <set>/images/<i>.jpg and <set>/samples.jsonl (one line per image: the spec, the 24 AU
// labels, where the eyes were drawn). build_synth_dataset.py then runs the real tracker on them.
//
// Train: random identities (age/gender/ethnicity mixes and local head, nose, mouth, chin, cheek,
// brow, eye and ear modifiers), expressions drawn per sample (the first DENSE_FROM: neutral, one AU, or a few at once;
// after them: many AUs at once, each independently,
// plus "nuisance" ARKit shapes we do not output, such as mouthFunnel or eyeSquint, so that the net
// learns that they are not our AUs), skin, light, pose, framing, background, degradation, and from
// WRINKLES_FROM on skin creases where the expression folds the skin (render.html, CREASES).
// Val: identities from another seed range; for each of the 24 AUs a ramp 0 -> 1 -> 0 with
// everything else neutral and the head moving a little (the one-AU-at-a-time test).
import { appendFileSync, existsSync, mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { AU_NAMES, arkitShapesOf } from '../../../web/src/auNames.js';
import { SYNTH_HEAD } from './build_synth_head.js';
import { rng } from './random.js';
import { launchChromium, serveRepo } from '../../../tests/helpers/browser.js';

const ROOT = join(dirname(fileURLToPath(import.meta.url)), '..', '..', '..');
const OUT = join(ROOT, '.cache', 'au', 'synth');
const VAL_SEED = 900001; // val identities come from their own seed range, never drawn for train
export const VAL_IDENTITIES = 6; // the validation set's identities (--identities)
const RAMP = [0, 0, 1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6, 1, 1, 5 / 6, 4 / 6, 3 / 6, 2 / 6, 1 / 6, 0];

const uniform = (r, a, b) => a + (b - a) * r();
const normal = (r, sd) => sd * Math.sqrt(-2 * Math.log(1 - r())) * Math.cos(2 * Math.PI * r());
const pick = (r, arr) => arr[Math.floor(r() * arr.length)];
const clampAbs = (x, m) => Math.max(-m, Math.min(m, x));

/** Our 24 labels from the unit weights: a sided AU is its unit, an unsided one the mean of both. */
export function labelsOf(weights) {
  return AU_NAMES.map((au) => { const u = arkitShapesOf(au); return u.reduce((s, n) => s + (weights[n] ?? 0), 0) / u.length; });
}

// Shapes we do not output, drawn as distractors (their look overlaps ours: funnel vs pucker, squint vs blink).
const NUISANCE = ['browInnerUp', 'cheekSquintLeft', 'cheekSquintRight', 'eyeSquintLeft', 'eyeSquintRight', 'mouthDimpleLeft',
  'mouthDimpleRight', 'mouthFunnel', 'mouthLeft', 'mouthRight', 'mouthPressLeft', 'mouthPressRight', 'mouthShrugLower', 'mouthShrugUpper'];
// AUs that cannot be on together (the same muscle pulled both ways, or a puff with an open mouth).
const EXCLUSIVE = [['jawLeft', 'jawRight'], ['eyeBlinkLeft', 'eyeWideLeft'], ['eyeBlinkRight', 'eyeWideRight'],
  ['browDownLeft', 'browOuterUpLeft'], ['browDownRight', 'browOuterUpRight'], ['mouthSmileLeft', 'mouthFrown'],
  ['mouthSmileRight', 'mouthFrown'], ['cheekPuff', 'jawOpen'], ['cheekPuff', 'mouthSmileLeft'], ['cheekPuff', 'mouthSmileRight'],
  ['cheekPuff', 'mouthStretchLeft'], ['cheekPuff', 'mouthStretchRight'], ['cheekPuff', 'mouthLowerDown'], ['cheekPuff', 'mouthUpperUp'],
  ['mouthPucker', 'mouthStretchLeft'], ['mouthPucker', 'mouthStretchRight']];
const excludes = (a, b) => EXCLUSIVE.some(([x, y]) => (x === a && y === b) || (x === b && y === a));

function setAu(weights, r, au, w) {
  const units = arkitShapesOf(au);
  // unsided AUs: mostly symmetric, sometimes one side stronger (real faces are not symmetric)
  const asym = units.length === 2 ? clampAbs(normal(r, 0.15), 0.5) : 0;
  units.forEach((u, i) => { weights[u] = Math.max(0, Math.min(1, w * (1 + (i ? -asym : asym)))); });
}

/** `count` draws of a NUISANCE shape, each set at up to 0.7 unless already set. */
function addNuisance(weights, r, count) {
  for (let k = 0; k < count; k++) {
    const u = pick(r, NUISANCE);
    if (!(u in weights)) weights[u] = 0.7 * r();
  }
}

function sampleExpression(r) {
  const weights = {};
  const mode = r();
  if (mode < 0.12) { /* neutral */ } else if (mode < 0.45) {
    setAu(weights, r, pick(r, AU_NAMES), r() ** 0.7);
  } else {
    const count = Math.min(5, 1 + Math.floor(-Math.log(1 - r()) * 1.5));
    const chosen = [];
    for (let tries = 0; chosen.length < count && tries < 20; tries++) {
      const au = pick(r, AU_NAMES);
      if (!chosen.includes(au) && !chosen.some((c) => excludes(c, au))) chosen.push(au);
    }
    for (const au of chosen) setAu(weights, r, au, r());
  }
  if (r() < 0.4) addNuisance(weights, r, 1 + Math.floor(2 * r()));
  if ((weights.jawOpen ?? 0) > 0.2 && r() < 0.3) weights.mouthClose = weights.jawOpen * r(); // lips closed over an open jaw
  return weights;
}

/**
 * Many AUs at once, each on independently (p = 0.3, in random order, skipping one that excludes an AU
 * already on), so every AU is set in about a quarter of these renders instead of 6 % of the sparse
 * ones, and no two AUs are set together more often than chance: the teacher's real faces tie them
 * (pucker with jaw, frown with stretch), and a net fed those pairs learns the ties as crosstalk.
 */
function sampleDenseExpression(r) {
  const weights = {};
  if (r() < 0.08) return weights;
  const order = AU_NAMES.map((au) => [r(), au]).sort((a, b) => a[0] - b[0]).map(([, au]) => au);
  const chosen = [];
  for (const au of order) {
    if (r() < 0.3 && !chosen.some((c) => excludes(c, au))) chosen.push(au);
  }
  for (const au of chosen) setAu(weights, r, au, r() ** 0.8);
  if (r() < 0.4) addNuisance(weights, r, 1);
  return weights;
}

/** Identity modifiers grouped as MakeHuman's sliders: one of each group (decr/incr, up/down, ...) at most. */
function identityGroups(targets) {
  const groups = new Map();
  for (const t of targets.filter((n) => n.startsWith('id:') && !n.includes('macrodetails/'))) {
    const key = t.replace(/-[a-z0-9]+$/, '').replace(/\/(l|r)-/, '/');
    if (!groups.has(key)) groups.set(key, []);
    groups.get(key).push(t);
  }
  return [...groups.values()];
}

function sampleIdentity(r, targets) {
  const weights = {};
  const macro = targets.filter((n) => n.includes('macrodetails/'));
  const k = 1 + Math.floor(3 * r());
  const total = uniform(r, 0.4, 1);
  const raw = Array.from({ length: k }, () => -Math.log(1 - r()));
  const sum = raw.reduce((a, b) => a + b, 0);
  raw.forEach((x) => { const t = pick(r, macro); weights[t] = (weights[t] ?? 0) + total * x / sum; });
  for (const group of identityGroups(targets)) {
    if (r() > 0.3) continue;
    const max = group[0].includes('/eyes/') ? 0.5 : 0.9;
    const w = max * r();
    // a left/right pair: usually both sides alike
    const sides = group.filter((n) => /\/(l|r)-/.test(n));
    if (sides.length) {
      const kind = pick(r, [...new Set(sides.map((n) => n.replace(/\/(l|r)-/, '/X-')))]);
      const asym = r() < 0.2;
      for (const s of ['l', 'r']) weights[kind.replace('/X-', `/${s}-`)] = asym ? max * r() : w;
    } else {
      weights[pick(r, group)] = w;
    }
  }
  return weights;
}

const SKIN_TONES = [[1.0, 0.95, 0.92], [1.0, 0.93, 0.88], [0.98, 0.86, 0.78], [0.95, 0.82, 0.72], [0.92, 0.76, 0.64], [0.80, 0.62, 0.48], [0.66, 0.47, 0.34], [0.50, 0.34, 0.24], [0.36, 0.24, 0.17], [0.26, 0.17, 0.12]];

function sampleLook(r, { still = false } = {}) {
  const tone = pick(r, SKIN_TONES).map((c) => c * uniform(r, 0.92, 1.08));
  const warm = uniform(r, -0.15, 0.15);
  const light = (i) => [1 + warm * i, 1, 1 - warm * i].map((c) => c * uniform(r, 0.9, 1.1));
  const hairTone = pick(r, [[0.05, 0.04, 0.04], [0.15, 0.09, 0.06], [0.35, 0.22, 0.12], [0.7, 0.55, 0.35], [0.55, 0.55, 0.55], [0.4, 0.15, 0.08]]);
  return {
    hair: { bald: r() < 0.12, line: uniform(r, 0.035, 0.085), drop: uniform(r, 0.6, 1.6), colour: hairTone.map((c) => c * uniform(r, 0.8, 1.2)) },
    pose: still ? null : { yaw: clampAbs(normal(r, 15), 40), pitch: clampAbs(normal(r, 9), 25), roll: clampAbs(normal(r, 7), 25) },
    gaze: { yaw: clampAbs(normal(r, 8), 20), pitch: clampAbs(normal(r, 6), 15) },
    camera: { fov: uniform(r, 25, 65), faceFrac: uniform(r, 0.28, 0.8), az: normal(r, 3), el: normal(r, 3), dx: normal(r, 0.08), dy: normal(r, 0.06) },
    skin: { variant: Math.floor(r() * 12), tone, roughness: uniform(r, 0.35, 0.85) },
    light: {
      sky: light(1), ground: light(-1).map((c) => c * uniform(r, 0.3, 0.8)), hemi: uniform(r, 0.2, 1.6),
      keyAz: uniform(r, -80, 80), keyEl: uniform(r, -20, 60), key: uniform(r, 0.2, 3), keyColour: light(2),
      fillAz: uniform(r, -90, 90), fillEl: uniform(r, -30, 40), fill: uniform(r, 0, 0.8),
      aces: r() < 0.5, exposure: uniform(r, 0.6, 1.4),
    },
    bg: r() < 0.25 ? { texture: -1, colour: [r(), r(), r()] } : { texture: Math.floor(r() * 32) },
    post: {
      blur: r() < 0.5 ? 0 : uniform(r, 0, 1.6), gain: uniform(r, 0.45, 1.3), contrast: uniform(r, 0.7, 1.2), saturation: uniform(r, 0.6, 1.3),
      noise: r() < 0.3 ? 0 : uniform(r, 0, 10), gray: r() < 0.06, jpeg: uniform(r, 0.35, 0.95), noiseSeed: Math.floor(r() * 1e9),
    },
  };
}

// Renders from this index on draw dense expressions: the first 18,000 (sparse) are the set the
// previous model was trained on, and stay byte-identical.
export const DENSE_FROM = 18000;
// Renders from this index on also draw skin creases (render.html, CREASES): the first 38,000 are the
// set the model before them was trained on, and stay byte-identical (the crease draws come after
// every other draw of a render, and a render without them runs the shader it ran before).
export const WRINKLES_FROM = 38000;

/**
 * How strongly this render folds the skin where its shapes move it (a quarter none: young, smooth skin),
 * and how deep every crease is at rest (half of them faint lines whatever the expression, as older faces).
 */
function sampleWrinkles(r) {
  const strength = r() < 0.25 ? 0 : uniform(r, 0.3, 1.2), slope = uniform(r, 0.2, 0.7), crease = uniform(r, 0.15, 0.5);
  return { strength, slope, crease, rest: strength > 0 && r() < 0.5 ? uniform(r, 0, 0.2) : 0 };
}

export function trainSpecs(count, seed, targets) {
  return Array.from({ length: count }, (_, i) => {
    const r = rng(seed + i * 7919);
    const identity = sampleIdentity(r, targets);
    const expression = i >= DENSE_FROM ? sampleDenseExpression(r) : sampleExpression(r);
    const look = sampleLook(r);
    const wrinkles = i >= WRINKLES_FROM ? { wrinkles: sampleWrinkles(r) } : {};
    return { i, identity: seed + i, ramp_au: -1, ramp_weight: 0, ...look, ...wrinkles, weights: { ...identity, ...expression }, labels: labelsOf(expression) };
  });
}

export function valSpecs(identities, targets) {
  const specs = [];
  for (let id = 0; id < identities; id++) {
    const r = rng(VAL_SEED + id * 104729);
    const identity = sampleIdentity(r, targets);
    AU_NAMES.forEach((au, k) => {
      const look = sampleLook(r, { still: true });
      const base = { yaw: normal(r, 8), pitch: normal(r, 5), roll: normal(r, 3) };
      RAMP.forEach((w, f) => {
        const expression = {};
        for (const u of arkitShapesOf(au)) expression[u] = w;
        const swing = Math.sin((2 * Math.PI * f) / RAMP.length);
        const pose = { yaw: base.yaw + 6 * swing, pitch: base.pitch + 3 * Math.cos((2 * Math.PI * f) / RAMP.length), roll: base.roll };
        specs.push({ i: specs.length, identity: VAL_SEED + id, ramp_au: k, ramp_weight: w, frame: f, ...look, pose,
          post: { ...look.post, noiseSeed: look.post.noiseSeed + f }, weights: { ...identity, ...expression }, labels: labelsOf(expression) });
      });
    });
  }
  return specs;
}

async function main() {
  const args = process.argv.slice(2);
  const opt = (name, dflt) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : dflt; };
  const set = opt('--set', 'train');
  const count = Number(opt('--count', set === 'train' ? 38000 : 0));
  const seed = Number(opt('--seed', 1));
  const identities = Number(opt('--identities', VAL_IDENTITIES));
  const start = Number(opt('--start', 0));
  if (!['train', 'val'].includes(set)) throw new Error('--set train|val');
  if (!existsSync(SYNTH_HEAD)) throw new Error(`${SYNTH_HEAD} is missing: run node models/au/synth/build_synth_head.js`);
  const dir = join(OUT, set);
  if (start === 0) rmSync(dir, { recursive: true, force: true });
  mkdirSync(join(dir, 'images'), { recursive: true });

  const { render, targets, close } = await openRenderer();
  const specs = set === 'train' ? trainSpecs(count, seed, targets) : valSpecs(identities, targets);
  console.log(`${set}: ${specs.length} samples, ${targets.length} targets`);
  const t0 = Date.now();
  const lines = [];
  for (const spec of specs.slice(start)) {
    const out = await render(spec);
    writeFileSync(join(dir, 'images', `${String(spec.i).padStart(6, '0')}.jpg`), Buffer.from(out.jpeg.split(',')[1], 'base64'));
    lines.push(JSON.stringify({ ...spec, eyes: out.eyes }));
    if (lines.length === 200 || spec === specs[specs.length - 1]) {
      appendFileSync(join(dir, 'samples.jsonl'), lines.join('\n') + '\n');
      lines.length = 0;
      const done = spec.i + 1 - start;
      console.log(`${spec.i + 1}/${specs.length}  ${(done / ((Date.now() - t0) / 1000)).toFixed(1)} img/s`);
    }
  }
  await close();
}

/**
 * The synth head in render.html in headless Chromium: render(spec) -> { jpeg (data URL), eyes }, the head's
 * target names, close(). Each render depends only on its spec.
 */
export async function openRenderer() {
  const server = await serveRepo({ '/synth-head.glb': readFileSync(SYNTH_HEAD) });
  const browser = await launchChromium();
  try {
    const page = await browser.newPage({ viewport: { width: 512, height: 384 } });
    page.on('pageerror', (e) => console.error('page:', e.message));
    await page.goto(server.url('/models/au/synth/render.html'));
    await page.waitForFunction(() => typeof window.init === 'function');
    const info = await page.evaluate(() => window.init('/synth-head.glb'));
    return {
      render: (spec) => page.evaluate((s) => window.renderSample(s), spec),
      targets: info.targets,
      close: async () => { await browser.close(); server.close(); },
    };
  } catch (err) {
    await browser.close();
    server.close();
    throw err;
  }
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  main().catch((err) => { console.error(`render_synth: ${err.stack ?? err}`); process.exit(1); });
}
