// Bounded libFuzzer run (ASan + UBSan) over the core's untrusted inputs: model files and the
// tracker's C ABI (wasm/tests/fuzz_core.cpp). Any crash, overflow or UB fails the test, and so does
// a failed C API call that leaves no error message (fuzz_core aborts on it).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, readdirSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT } from './helpers/fixtures.js';

const CLANG = ['clang++-14', 'clang++'].find((c) => spawnSync(c, ['--version'], { stdio: 'ignore' }).status === 0);
const SECONDS = Number(process.env.AUMOTION_FUZZ_SECONDS ?? 30);

test(`fuzzing the model loaders and tracker entry points for ${SECONDS} s finds nothing`, { skip: CLANG ? false : 'needs clang++ with libFuzzer (installed with emscripten: apt-get install emscripten)', timeout: 300000 }, () => {
  const out = join(ROOT, 'build', 'fuzz');
  mkdirSync(out, { recursive: true });
  const exe = join(out, 'fuzz_core');
  const srcs = readdirSync(join(ROOT, 'wasm', 'src')).filter((f) => f.endsWith('.cpp')).map((f) => join('wasm', 'src', f));
  const b = spawnSync(CLANG, ['-g', '-O1', '-std=c++17', '-fsanitize=fuzzer,address,undefined', '-fno-sanitize-recover=undefined',
    '-Iwasm/src', ...srcs, 'wasm/tests/fuzz_core.cpp', '-o', exe], { cwd: ROOT, encoding: 'utf8' });
  assert.equal(b.status, 0, b.stderr);
  const corpus = mkdtempSync(join(tmpdir(), 'aumotion-fuzz-'));
  try {
    const det = readFileSync(join(ROOT, 'models', 'face_detector.bin'));
    const sdm = readFileSync(join(ROOT, 'models', 'sdm68.bin'));
    writeFileSync(join(corpus, 'det'), Buffer.concat([Buffer.from([1]), det]));
    writeFileSync(join(corpus, 'sdm'), Buffer.concat([Buffer.from([0]), sdm.subarray(0, 60000)]));
    writeFileSync(join(corpus, 'frame'), Buffer.concat([Buffer.from([2]), Buffer.from(Array.from({ length: 2048 }, (_, i) => i & 255))]));
    writeFileSync(join(corpus, 'box'), Buffer.concat([Buffer.from([3]), Buffer.alloc(200)]));
    writeFileSync(join(corpus, 'pose'), Buffer.concat([Buffer.from([4]), Buffer.alloc(600)]));
    writeFileSync(join(corpus, 'settings'), Buffer.concat([Buffer.from([5]), Buffer.from(new Float32Array([0.5, 500, 500, 320, 240]).buffer), Buffer.from([3, 64, 48, 4])]));
    const r = spawnSync(exe, [`-max_total_time=${SECONDS}`, '-rss_limit_mb=2048', '-max_len=100000', `-artifact_prefix=${out}/`, corpus],
      { cwd: ROOT, encoding: 'utf8', env: { ...process.env, AUMOTION_MODELS: join(ROOT, 'models') }, maxBuffer: 1 << 26 });
    const summary = /Done (\d+) runs/.exec(r.stderr);
    console.log(`libFuzzer: ${summary ? summary[1] : '?'} runs in ${SECONDS} s`);
    assert.equal(r.status, 0, r.stderr.split('\n').slice(-40).join('\n'));
  } finally {
    rmSync(corpus, { recursive: true, force: true });
  }
});
