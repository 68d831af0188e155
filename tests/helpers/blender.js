// Blender (headless) as the reference DCC tool: what it makes of a .glb (tests/helpers/blender_gltf_report.py).
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { join } from 'node:path';
import { ROOT } from './fixtures.js';

export const HAVE_BLENDER = spawnSync('blender', ['--version'], { stdio: 'ignore' }).status === 0;
export const SKIP_BLENDER = HAVE_BLENDER ? false : 'needs Blender (apt-get install blender)';

/** Imports `glbPath` into Blender: { fps, objects: { name: { curves, shape_keys?, shape_key_curves? } }, version }. */
export function blenderReport(glbPath) {
  const r = spawnSync('blender', ['-b', '--factory-startup', '--python', join(ROOT, 'tests', 'helpers', 'blender_gltf_report.py'), '--', glbPath],
    { encoding: 'utf8', maxBuffer: 1 << 26, timeout: 300_000 });
  const line = r.stdout.split('\n').find((l) => l.startsWith('REPORT '));
  assert.ok(line, `Blender printed no report (status ${r.status}):\n${r.stdout.slice(-2000)}\n${r.stderr.slice(-2000)}`);
  return JSON.parse(line.slice(7));
}
