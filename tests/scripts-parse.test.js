// The JavaScript the suite never imports (the bench, the model and avatar build scripts) still has to
// parse: a syntax error there shows only when someone runs `npm run bench` or rebuilds a model.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { join, relative } from 'node:path';
import { ROOT } from './helpers/fixtures.js';

const DIRS = ['tests/bench', 'models', 'bin'];

function scripts(dir) {
  return readdirSync(join(ROOT, dir), { withFileTypes: true }).flatMap((e) => {
    const path = join(dir, e.name);
    if (e.isDirectory()) return scripts(path);
    return /\.(m?js)$/.test(e.name) ? [path] : [];
  });
}

test('every bench, model-build and CLI script parses (node --check)', () => {
  const files = DIRS.flatMap(scripts);
  assert.ok(files.length >= 15, `scripts found: ${files.length}`);
  const broken = files.map((f) => [f, spawnSync(process.execPath, ['--check', join(ROOT, f)], { encoding: 'utf8' })])
    .filter(([, r]) => r.status !== 0)
    .map(([f, r]) => `${relative(ROOT, join(ROOT, f))}: ${r.stderr.split('\n').find((l) => /Error/.test(l)) ?? r.stderr}`);
  assert.deepEqual(broken, []);
});
