// The synthetic-face label source (models/au/synth/): what it draws and how it labels it.
//
// The renders themselves are training data (minutes of Chromium), so the suite checks the parts a
// mistake would silently poison: the 24 labels made from the Face Units weights (unsided AUs =
// mean of both sides), the sampler's reproducibility and its exclusions, the one-AU ramps of the
// validation set, and, when the anny wheel is in .cache/anny (the avatar build fetches it), the
// synth head's targets: every Face Unit the labels need, identity targets, eye motions.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { AU_NAMES, arkitShapesOf } from '../web/src/auNames.js';
import { DENSE_FROM, WRINKLES_FROM, labelsOf, trainSpecs, valSpecs } from '../models/au/synth/render_synth.js';
import { EXPRESSION_UNITS } from '../models/au/synth/build_synth_head.js';
import { neutralPartnerOf } from '../models/au/synth/render_neutral_partners.mjs';
import { ROOT } from './helpers/fixtures.js';

// A stand-in for the head's target list: the Face Units and a few identity targets of each kind.
const TARGETS = [...EXPRESSION_UNITS, 'id:macrodetails/african-female-young', 'id:macrodetails/asian-male-old',
  'id:nose/nose-trans-up', 'id:nose/nose-trans-down', 'id:eyes/l-eye-trans-in', 'id:eyes/r-eye-trans-in', 'id:head/head-oval', 'id:head/head-round'];
const AU = Object.fromEntries(AU_NAMES.map((n, i) => [n, i]));

test('labels: a sided AU is its Face Unit, an unsided one the mean of Left and Right', () => {
  const y = labelsOf({ eyeBlinkLeft: 0.8, noseSneerLeft: 1, noseSneerRight: 0.5, mouthFunnel: 1, browInnerUp: 1 });
  assert.equal(y.length, 24);
  assert.equal(y[AU.eyeBlinkLeft], 0.8);
  assert.equal(y[AU.eyeBlinkRight], 0);
  assert.equal(y[AU.noseSneer], 0.75);
  // shapes we do not output label nothing
  assert.equal(y.reduce((s, v) => s + v, 0), 0.8 + 0.75);
  for (const au of AU_NAMES) for (const u of arkitShapesOf(au)) assert.ok(EXPRESSION_UNITS.includes(u), `${au} needs Face Unit ${u}`);
});

test('training specs: reproducible from the seed, labels in 0..1, exclusive AUs never together', () => {
  const a = trainSpecs(400, 7, TARGETS), b = trainSpecs(400, 7, TARGETS), c = trainSpecs(50, 8, TARGETS);
  assert.deepEqual(a, b);
  assert.notDeepEqual(a.slice(0, 50).map((s) => s.labels), c.map((s) => s.labels));
  const active = new Array(24).fill(0);
  for (const s of a) {
    assert.deepEqual(s.labels, labelsOf(s.weights));
    for (const [k, v] of s.labels.entries()) { assert.ok(v >= 0 && v <= 1); if (v > 0.05) active[k]++; }
    for (const [x, y] of [['jawLeft', 'jawRight'], ['eyeBlinkLeft', 'eyeWideLeft'], ['cheekPuff', 'jawOpen']]) {
      assert.ok(!(s.labels[AU[x]] > 0 && s.labels[AU[y]] > 0), `sample ${s.i}: ${x} with ${y}`);
    }
    assert.ok(Object.keys(s.weights).every((n) => TARGETS.includes(n)), `sample ${s.i} names a target the head lacks`);
  }
  // every AU is drawn in at least 2 % of the samples (1/24 of the single-AU ones plus combinations;
  // mouthFrown, which excludes both smiles, is the rarest)
  for (const [k, n] of active.entries()) assert.ok(n >= 8, `${AU_NAMES[k]} active in only ${n} of 400`);
});

test('dense training specs (from DENSE_FROM on): many AUs at once, each about as often, exclusions kept', () => {
  const all = trainSpecs(DENSE_FROM + 600, 1, TARGETS), dense = all.slice(DENSE_FROM);
  // the sparse renders before DENSE_FROM are the same whatever the count (the shipped set stays reproducible)
  assert.deepEqual(trainSpecs(300, 1, TARGETS), all.slice(0, 300));
  const active = new Array(24).fill(0);
  let on = 0;
  for (const s of dense) {
    assert.deepEqual(s.labels, labelsOf(s.weights));
    const set = s.labels.map((v) => v > 0);
    on += set.filter(Boolean).length;
    set.forEach((v, k) => { if (v) active[k]++; });
    for (const [x, y] of [['jawLeft', 'jawRight'], ['eyeBlinkLeft', 'eyeWideLeft'], ['cheekPuff', 'jawOpen'], ['mouthSmileLeft', 'mouthFrown']]) {
      assert.ok(!(set[AU[x]] && set[AU[y]]), `sample ${s.i}: ${x} with ${y}`);
    }
  }
  const mean = on / dense.length;
  assert.ok(mean > 4 && mean < 8, `${mean.toFixed(2)} AUs on per render`);
  // each AU on in 8-40 % of the renders (exclusions make cheekPuff and mouthFrown the rarest), 6 % in the sparse ones
  for (const [k, n] of active.entries()) assert.ok(n >= 0.08 * dense.length && n <= 0.4 * dense.length, `${AU_NAMES[k]} on in ${n} of ${dense.length}`);
});

test('crease specs (from WRINKLES_FROM on): a depth per render, a quarter none; the renders before them unchanged', () => {
  const all = trainSpecs(WRINKLES_FROM + 800, 1, TARGETS), creased = all.slice(WRINKLES_FROM);
  // the crease draws come after every other draw of a render, so the renders before WRINKLES_FROM (the set
  // the model before them was trained on) keep their specs: checked when they came, sha1 of the first 38,000 specs
  assert.ok(all.slice(0, WRINKLES_FROM).every((s) => !('wrinkles' in s)));
  const none = creased.filter((s) => s.wrinkles.strength === 0).length;
  assert.ok(none > 0.18 * creased.length && none < 0.32 * creased.length, `${none} of ${creased.length} without creases`);
  for (const { wrinkles: w, i } of creased) {
    assert.ok(w.strength === 0 || (w.strength >= 0.3 && w.strength <= 1.2), `render ${i}: strength ${w.strength}`);
    assert.ok(w.slope >= 0.2 && w.slope <= 0.7 && w.crease >= 0.15 && w.crease <= 0.5, `render ${i}: ${JSON.stringify(w)}`);
    assert.ok(w.rest >= 0 && w.rest <= 0.2 && (w.strength > 0 || w.rest === 0), `render ${i}: resting creases ${w.rest}`);
  }
});

test('the renderer creases only Face Units the head has', () => {
  const html = readFileSync(join(ROOT, 'models', 'au', 'synth', 'render.html'), 'utf8');
  const table = html.slice(html.indexOf('const CREASES = ['), html.indexOf('];', html.indexOf('const CREASES = [')));
  const units = [...table.matchAll(/\['(\w+)', (\d)/g)].map((m) => [m[1], Number(m[2])]);
  assert.ok(units.length >= 12, `${units.length} creases`);
  for (const [u, kind] of units) {
    assert.ok(EXPRESSION_UNITS.includes(u), `crease on ${u}, not a Face Unit of the head`);
    assert.ok(kind >= 0 && kind < 4, `${u}: crease kind ${kind}`);
  }
  for (const au of ['noseSneer', 'browDownLeft', 'browDownRight', 'mouthPucker', 'mouthFrown']) {
    for (const u of arkitShapesOf(au)) assert.ok(units.some(([n]) => n === u), `${u} folds no skin`);
  }
});

test('validation specs: per identity, one ramp 0 -> 1 -> 0 per AU with every other AU at 0', () => {
  const v = valSpecs(2, TARGETS);
  assert.equal(v.length, 2 * 24 * 15);
  const train = new Set(trainSpecs(2000, 1, TARGETS).map((s) => s.identity));
  for (const s of v) {
    assert.ok(!train.has(s.identity), 'a validation identity is also a training one');
    s.labels.forEach((y, k) => assert.equal(y, k === s.ramp_au ? s.ramp_weight : 0));
  }
  const ramp = v.filter((s) => s.identity === v[0].identity && s.ramp_au === AU.cheekPuff).map((s) => s.ramp_weight);
  assert.equal(Math.max(...ramp), 1);
  assert.equal(ramp[0], 0);
  assert.equal(ramp.at(-1), 0);
});

const WHEEL = join(ROOT, '.cache', 'anny', 'anny-0.6.2-py3-none-any.whl');
test('neutral partners (the neutral-reference probe): the identity kept, every shape off, the pose near, reproducible', () => {
  const specs = trainSpecs(DENSE_FROM + 200, 1, TARGETS).slice(DENSE_FROM).map((s) => ({ ...s, eyes: [[1, 2], [3, 4]] }));
  const pairs = specs.map((s, row) => [s, neutralPartnerOf(s, row)]);
  assert.deepEqual(pairs.map(([, p]) => p), specs.map((s, row) => neutralPartnerOf(s, row)));
  const moved = [];
  for (const [row, [s, p]] of pairs.entries()) {
    const identity = Object.fromEntries(Object.entries(s.weights).filter(([k]) => k.startsWith('id:')));
    assert.deepEqual(p.weights, identity);
    assert.deepEqual(p.labels, new Array(24).fill(0));
    assert.ok(Object.keys(s.weights).length > Object.keys(identity).length || s.labels.every((v) => v === 0));
    assert.equal(p.row, row);
    assert.ok(!('eyes' in p), 'the partner is drawn again, its eyes come from its own render');
    for (const key of ['skin', 'light', 'camera', 'bg', 'hair']) assert.deepEqual(p[key], s[key], key);
    assert.equal(p.post.noiseSeed, s.post.noiseSeed + 1);
    moved.push(Math.abs(p.pose.yaw - s.pose.yaw), Math.abs(p.pose.pitch - s.pose.pitch));
  }
  moved.sort((a, b) => a - b);
  assert.ok(moved[moved.length >> 1] > 0.5 && moved[moved.length - 1] < 20, `pose change median ${moved[moved.length >> 1]}, max ${moved.at(-1)}`);
});

test('synth head: Face Units, identity targets and their eye motions', { skip: !existsSync(WHEEL) && `needs ${WHEEL} (node models/avatar/build_avatar.js fetches it)` }, async () => {
  const { build } = await import('../models/avatar/build_avatar.js');
  const { synthTargetSet } = await import('../models/au/synth/build_synth_head.js');
  let made;
  await build({ targetSet: (ctx) => (made = synthTargetSet(ctx)) });
  const names = made.targets.map((t) => t.name);
  assert.deepEqual(names.slice(0, EXPRESSION_UNITS.length), EXPRESSION_UNITS);
  const identity = names.filter((n) => n.startsWith('id:'));
  assert.ok(identity.length > 200, `${identity.length} identity targets`);
  assert.ok(identity.filter((n) => n.includes('macrodetails/')).length === 18, 'age x gender x ethnicity macros');
  assert.ok(!identity.some((n) => /eye-scale|baby/.test(n)), 'targets the fixed eye spheres cannot follow are left out');
  // a child's head sits lower on a shorter body: the target is taken relative to the neck joint,
  // so the head stays on its pivot (the eyes move by centimetres, not decimetres; a longer neck
  // lifts the head by up to 5.4 cm)
  for (const [n, e] of Object.entries(made.extras.eyes)) {
    assert.ok(Math.hypot(...e.left.shift) < 0.06 && Math.abs(e.left.scale) < 0.3, `${n} moves the left eye by ${e.left.shift}`);
  }
});
