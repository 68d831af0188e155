#!/usr/bin/env node
// Builds the synthetic-face head used to render exact AU training labels:
// .cache/au/synth/synth-head.glb, the default avatar's head (models/avatar/build_avatar.js, the same
// cut, parts and texture) with morph targets for
//   * 43 of the 52 Face Units ARKit targets (all but the eight eyeLook* ones, which turn the eye
//     helper: the renderer turns the eye spheres instead, and tongueOut), named by their ARKit names;
//   * identity targets from MakeHuman (mpfb2 in the same anny wheel, CC0): age / gender / ethnicity
//     ("macrodetails") and the local head, nose, mouth, chin, cheek, forehead, brow, eye, ear and
//     neck modifiers, named `id:<folder>/<file>`.
// An identity target also moves MakeHuman's eye helper; the eye spheres of the glb are separate
// nodes, so for each identity target extras.aumotion.targets.eyes holds the helper's mean shift and
// radial scale per eye, which the renderer applies to the EyeLeft / EyeRight nodes.
//
//   node models/au/synth/build_synth_head.js            # -> .cache/au/synth/synth-head.glb (~20 s)
//   node models/au/synth/build_synth_head.js --out x.glb
//
// Deterministic (the same wheel, the same file). Nothing here is committed: the glb is an input of
// render_synth.js, whose output build_synth_dataset.py passes through the real tracker.
import { mkdirSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { gunzipSync } from 'node:zlib';
import { build, readFaceUnit, parseTarget, DATA } from '../../avatar/build_avatar.js';

const ROOT = join(dirname(fileURLToPath(import.meta.url)), '..', '..', '..');
export const SYNTH_HEAD = join(ROOT, '.cache', 'au', 'synth', 'synth-head.glb');
const DM = 0.1; // MakeHuman decimetres -> metres

/** The Face Units the renderer drives (ARKit names). */
export const EXPRESSION_UNITS = [
  'browDownLeft', 'browDownRight', 'browInnerUp', 'browOuterUpLeft', 'browOuterUpRight', 'cheekPuff',
  'cheekSquintLeft', 'cheekSquintRight', 'eyeBlinkLeft', 'eyeBlinkRight', 'eyeSquintLeft', 'eyeSquintRight',
  'eyeWideLeft', 'eyeWideRight', 'jawForward', 'jawLeft', 'jawOpen', 'jawRight', 'mouthClose',
  'mouthDimpleLeft', 'mouthDimpleRight', 'mouthFrownLeft', 'mouthFrownRight', 'mouthFunnel', 'mouthLeft',
  'mouthLowerDownLeft', 'mouthLowerDownRight', 'mouthPressLeft', 'mouthPressRight', 'mouthPucker',
  'mouthRight', 'mouthRollLower', 'mouthRollUpper', 'mouthShrugLower', 'mouthShrugUpper', 'mouthSmileLeft',
  'mouthSmileRight', 'mouthStretchLeft', 'mouthStretchRight', 'mouthUpperUpLeft', 'mouthUpperUpRight',
  'noseSneerLeft', 'noseSneerRight',
];

// Identity modifiers: the local MakeHuman folders whose targets shape a head (eye-scale targets
// are left out: they resize the eye socket, which the fixed eye spheres cannot follow), and the
// macro targets of age, gender and ethnicity (babies left out for the same reason).
const IDENTITY_FOLDERS = ['head', 'nose', 'mouth', 'chin', 'cheek', 'forehead', 'eyebrows', 'eyes', 'ears', 'neck'];
const IDENTITY_SKIP = /eye-scale|measure-neck/;
const MACRO = /^macrodetails\/(african|asian|caucasian)-(female|male)-(child|young|old)\.target\.gz$/;

function identityNames(zip) {
  const prefix = `${DATA}mpfb2/targets/`;
  return zip.names().filter((n) => n.startsWith(prefix) && n.endsWith('.target.gz')).map((n) => n.slice(prefix.length))
    .filter((n) => MACRO.test(n) || (IDENTITY_FOLDERS.includes(n.split('/')[0]) && n.split('/').length === 2 && !IDENTITY_SKIP.test(n)))
    .sort();
}

const mean3 = (arr) => arr.reduce((s, d) => [s[0] + d[0] / arr.length, s[1] + d[1] / arr.length, s[2] + d[2] / arr.length], [0, 0, 0]);

/** How a target moves one eye helper: mean shift (metres) and relative radial scale. */
function eyeMotion(obj, helper, deltas) {
  const P = obj.positions;
  const pts = helper.map((i) => [P[3 * i], P[3 * i + 1], P[3 * i + 2]]);
  const moved = helper.map((i, k) => { const d = deltas.get(i) ?? [0, 0, 0]; return [pts[k][0] + d[0], pts[k][1] + d[1], pts[k][2] + d[2]]; });
  const c0 = mean3(pts), c1 = mean3(moved);
  const radius = (ps, c) => ps.reduce((s, p) => s + Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]), 0) / ps.length;
  return { shift: [(c1[0] - c0[0]) * DM, (c1[1] - c0[1]) * DM, (c1[2] - c0[2]) * DM], scale: radius(moved, c1) / radius(pts, c0) - 1 };
}

/** The target relative to the neck joint: age and height targets move the whole head (a child is
 * shorter), which would move it off the Head node's pivot and tear the neck cap. */
function relativeToNeck(deltas, neck, vertices) {
  const shift = mean3(neck.map((i) => deltas.get(i) ?? [0, 0, 0]));
  if (Math.hypot(...shift) < 1e-6) return deltas;
  const out = new Map();
  for (const i of vertices) { const d = deltas.get(i) ?? [0, 0, 0]; out.set(i, [d[0] - shift[0], d[1] - shift[1], d[2] - shift[2]]); }
  return out;
}

export function synthTargetSet({ zip, obj, keptAll, eyes, eyeHelpers }) {
  const keep = (map) => { const out = new Map(); for (const [i, d] of map) if (keptAll.has(i) && !eyes.has(i)) out.set(i, d); return out; };
  const targets = EXPRESSION_UNITS.map((name) => ({ name, deltas: keep(readFaceUnit(zip, obj, name)) }));
  const eyeMotions = {};
  const neck = obj.faces.filter((f) => f.group === 'joint-neck').flatMap((f) => f.v);
  const moving = [...keptAll, ...eyeHelpers.left, ...eyeHelpers.right]; // what a head-wide shift must move
  for (const rel of identityNames(zip)) {
    const text = gunzipSync(zip.read(`${DATA}mpfb2/targets/${rel}`)).toString('utf8');
    const deltas = relativeToNeck(parseTarget(text, obj.vertexCount, rel), neck, moving);
    const name = `id:${rel.replace(/\.target\.gz$/, '')}`;
    const kept = keep(deltas);
    if (kept.size === 0) continue;
    targets.push({ name, deltas: kept });
    eyeMotions[name] = { left: eyeMotion(obj, eyeHelpers.left, deltas), right: eyeMotion(obj, eyeHelpers.right, deltas) };
  }
  return { targets, extras: { expression: EXPRESSION_UNITS, eyes: eyeMotions }, sideReport: [], swapped: [] };
}

async function main() {
  const args = process.argv.slice(2);
  const outArg = args.indexOf('--out');
  const out = outArg >= 0 ? args[outArg + 1] : SYNTH_HEAD;
  const t0 = Date.now();
  const { glb, aus } = await build({ targetSet: synthTargetSet });
  mkdirSync(dirname(out), { recursive: true });
  writeFileSync(out, glb);
  const identity = aus.filter((t) => t.name.startsWith('id:')).length;
  console.log(`wrote ${out}: ${(glb.length / 1e6).toFixed(1)} MB, ${aus.length - identity} expression + ${identity} identity targets, ${((Date.now() - t0) / 1000).toFixed(0)} s`);
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  main().catch((err) => { console.error(`build_synth_head: ${err.stack ?? err}`); process.exit(1); });
}
