// models/au24.eval.json (models/au/evaluate.py) against the bars and definitions it states. The
// model card and docs/BENCHMARKS.md copy their per-AU tables from it, so a flag that disagrees with
// its own numbers would be published as it stands. AU_EVAL_JSON=path checks another such file.
// Also: the benchmark's "AU response" section renders from such a file.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { AU_NAMES } from '../web/src/auNames.js';
import { ROOT } from './helpers/fixtures.js';
import { EVAL_JSON, auResponseSection, loadEval } from './bench/auResponseSection.js';

const SOURCE = process.env.AU_EVAL_JSON ?? EVAL_JSON;
const ev = process.env.AU_EVAL_JSON ? JSON.parse(readFileSync(process.env.AU_EVAL_JSON, 'utf8')) : loadEval(ROOT);
const ISSUE_BAR = { r_min: 0.8, crosstalk_max: 0.2 }; // issue 12: every AU on held-out synthetic ramps
const TEACHER_MOVES_STD = 0.05; // train_au.metrics

/** A skip message naming what is missing, or false when the section was measured. */
function skipFor(key) {
  if (!ev) return `needs ${EVAL_JSON} (python3 models/au/evaluate.py)`;
  if (!ev[key]) return `${SOURCE} has no ${key} section`;
  return ev[key].skipped ? `${SOURCE}: ${key} was not measured (${ev[key].skipped})` : false;
}

test('synthetic ramps: each pass flag is r ≥ r_min and crosstalk ≤ crosstalk_max, a bar no looser than the issue\'s', { skip: skipFor('synthetic_ramps') }, () => {
  const { bar, per_au: perAu, passed, failed } = ev.synthetic_ramps;
  assert.ok(bar.r_min >= ISSUE_BAR.r_min && bar.crosstalk_max <= ISSUE_BAR.crosstalk_max, `bar ${JSON.stringify(bar)} is looser than ${JSON.stringify(ISSUE_BAR)}`);
  assert.deepEqual(Object.keys(perAu), [...AU_NAMES]);
  for (const [au, s] of Object.entries(perAu)) {
    const meets = s.r != null && s.r >= bar.r_min && s.crosstalk != null && s.crosstalk <= bar.crosstalk_max;
    assert.equal(s.pass, meets, `${au}: pass ${s.pass} but r ${s.r}, crosstalk ${s.crosstalk}`);
    if (!s.frames) continue;
    assert.ok(s.crosstalk_au !== au && (s.crosstalk_au == null || AU_NAMES.includes(s.crosstalk_au)), `${au}: crosstalk AU ${s.crosstalk_au}`);
    if (s.flat) assert.equal(s.r, null, `${au}: a flat output has no r`);
    if (s.out_at_1 != null && s.out_at_0 != null) assert.ok(Math.abs(s.out_at_1 - s.out_at_0 - s.response) < 2e-4, `${au}: response is out@1 − out@0`);
  }
  assert.equal(passed, Object.values(perAu).filter((s) => s.pass).length, 'the pass count');
  assert.deepEqual(failed, AU_NAMES.filter((au) => !perAu[au].pass), 'the failing AUs');
});

test('expression AUROC: values in 0..1 on both systems, with both classes counted', { skip: skipFor('expression_auroc') }, () => {
  const { tests, emotion_counts: counts } = ev.expression_auroc;
  assert.ok(tests.length > 0);
  for (const t of tests) {
    for (const split of ['val', 'all']) {
      const d = t[split];
      assert.equal(d.n_emotion, counts[split][t.emotion] ?? 0, `${t.au}/${t.emotion} ${split}: count`);
      assert.equal(d.n_neutral, counts[split].neutral ?? 0, `${t.au}/${t.emotion} ${split}: neutral count`);
      for (const sys of ['ours', 'mediapipe']) {
        const a = d[sys].auroc;
        if (d.n_emotion && d.n_neutral) assert.ok(a >= 0 && a <= 1, `${t.au}/${t.emotion} ${split} ${sys}: AUROC ${a}`);
        else assert.equal(a, null);
      }
    }
    assert.ok(t.val.n_emotion <= t.all.n_emotion, `${t.au}/${t.emotion}: val is part of all`);
  }
});

test('teacher validation: the moved AUs are those with teacher std > 0.05, and their loss is part of the whole', { skip: skipFor('teacher_validation') }, () => {
  const t = ev.teacher_validation;
  assert.deepEqual(t.moved_aus, AU_NAMES.filter((au) => t.per_au[au].teacher_std > TEACHER_MOVES_STD));
  assert.ok(t.loss_sum_sq_moved <= t.loss_sum_sq + 1e-4, `loss over the moved AUs ${t.loss_sum_sq_moved} > over all ${t.loss_sum_sq}`);
  const pooled = Object.values(t.by_source).reduce((s, b) => s + b.count * b.loss_sum_sq, 0) / t.count;
  assert.ok(Math.abs(pooled - t.loss_sum_sq) < 1e-3, `per-source losses pool to ${pooled}, not ${t.loss_sum_sq}`);
});

test('AU response: the yes counts are the verdicts per AU', { skip: skipFor('au_response') }, () => {
  for (const [avatar, a] of Object.entries(ev.au_response.avatars)) {
    for (const [sys, yes] of Object.entries(a.yes)) {
      const verdicts = Object.values(a.per_au).filter((e) => e[sys]?.verdict === 'yes').length;
      assert.equal(yes, verdicts, `${avatar} ${sys}`);
    }
  }
});

test('clip curves: p95 ≤ max, and the plotted clips are those where ours and MediaPipe differ most', { skip: skipFor('clip_curves') }, () => {
  const { clips, plotted_clips: plotted } = ev.clip_curves;
  for (const [clip, c] of Object.entries(clips)) {
    for (const [au, v] of Object.entries(c.per_au)) for (const sys of ['ours', 'mediapipe']) assert.ok(v[sys].p95 <= v[sys].max, `${clip} ${au} ${sys}`);
  }
  const rest = Object.keys(clips).filter((c) => !plotted.includes(c));
  for (const p of plotted) for (const c of rest) assert.ok(clips[p].difference >= clips[c].difference, `${p} plotted before ${c}`);
});

// A small eval file of the shape evaluate.py writes: two AUs ramped, one avatar, made-up numbers.
function sampleEval({ stale = false } = {}) {
  const ramp = (r, crosstalk, pass) => ({ frames: 40, r, flat: false, crosstalk, crosstalk_au: 'jawOpen', pass });
  return {
    generated_by: 'python3 models/au/evaluate.py --au-response /tmp/aur', date: '2030-01-02',
    model: { path: 'models/au24.int8.onnx', sha256: 'abcdef0123456789' },
    synthetic_ramps: { source: '.cache/au/synth/val', identities: 5, bar: { r_min: 0.8, crosstalk_max: 0.2 }, passed: 1, failed: ['cheekPuff'],
      per_au: { mouthPucker: ramp(0.91, 0.05, true), cheekPuff: ramp(0.42, 0.31, false) } },
    au_response: { source: '/tmp/aur/results.json', criteria: { yes: 'r >= 0.5 and resp >= 0.1' }, tracks_older_than_default_model: stale,
      avatars: { 'ict-facekit': { yes: { ours: 1, mediapipe: 0 }, per_au: { mouthPucker: { ours: { verdict: 'yes', r: 0.77 }, mediapipe: { verdict: 'no', r: 0.12 } } } } } },
  };
}

test('the benchmark section copies the ramps and the avatar verdicts, with the command that made them', () => {
  const md = auResponseSection(sampleEval()).join('\n');
  assert.match(md, /^## AU response \(one AU at a time\)$/m);
  assert.ok(md.includes('`python3 models/au/evaluate.py --au-response /tmp/aur` on 2030-01-02'), 'names the command and the date');
  assert.ok(md.includes('**1 of 24 pass**; not: cheekPuff'));
  assert.ok(md.includes('| ict-facekit | 1 | 0 |'), 'the yes counts per avatar');
  const row = (au) => md.split('\n').find((l) => l.startsWith(`| ${au} |`));
  assert.equal(row('mouthPucker'), '| mouthPucker | 0.91 | 0.05 (jawOpen) | yes | yes (r 0.77) | no (r 0.12) |');
  assert.equal(row('cheekPuff'), '| cheekPuff | 0.42 | 0.31 (jawOpen) | **no** | — | — |');
  assert.equal(md.split('\n').filter((l) => /^\| [a-zA-Z]+ \|/.test(l) && !l.startsWith('| AU') && !l.startsWith('| avatar') && !l.startsWith('| ict')).length, AU_NAMES.length, 'one row per AU');
  assert.ok(!md.includes('Stale'));
  assert.ok(auResponseSection(sampleEval({ stale: true })).join('\n').includes('**Stale:**'), 'says when the tracks predate the model');
});

test('the benchmark section says what to run when the eval file or a section is missing', () => {
  assert.match(auResponseSection(null).join('\n'), /Not measured: `models\/au24\.eval\.json` is absent\. Make it with `python3 models\/au\/evaluate\.py/);
  const partial = { ...sampleEval(), synthetic_ramps: { skipped: 'missing .cache/au/synth/val/crops.npy' } };
  const md = auResponseSection(partial).join('\n');
  assert.ok(md.includes('Synthetic ramps: not measured — missing .cache/au/synth/val/crops.npy.'));
  assert.ok(md.includes('| mouthPucker | yes (r 0.77) | no (r 0.12) |'), 'the avatar columns alone');
});
