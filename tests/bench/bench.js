#!/usr/bin/env node
// `npm run bench`: per-stage cost of the tracker on 640x480 frames, WASM (Node) and native, on the
// same frames. Writes docs/BENCHMARKS.md (regenerated, never hand-edited).
import { spawnSync } from 'node:child_process';
import { createServer } from 'node:http';
import { existsSync, mkdtempSync, readFileSync, rmSync, statSync, writeFileSync } from 'node:fs';
import { extname, normalize } from 'node:path';
import { cpus, tmpdir } from 'node:os';
import { join } from 'node:path';
import { createFaceTracker } from '../../web/src/faceTracker.js';
import { loadCore } from '../../web/src/core.js';
import { createAuRegressor, AU_INPUT_SIZE, AU_MODEL_FLOAT_URL } from '../../web/src/auRegressor.js';
import { ROOT, SHARED, HAVE_SHARED, HAVE_FFMPEG, samplePhoto, warpFrame } from '../helpers/fixtures.js';
import { stats, timeStages } from './stages.js';

const W = 640, H = 480;
const CLIPS = ['liveportrait_driving--d0.mp4', 'pyfeat_testdata--single_face.mp4', 'spectre_mead--M003_level_1_happy_024.mp4'];

function decodeScaled(clip, maxFrames) {
  const r = spawnSync('ffmpeg', ['-v', 'error', '-i', join(SHARED, 'videos', clip), '-frames:v', String(maxFrames),
    '-vf', `scale=${W}:${H}:force_original_aspect_ratio=decrease,pad=${W}:${H}:(ow-iw)/2:(oh-ih)/2`, '-f', 'rawvideo', '-pix_fmt', 'rgba', 'pipe:1'], { maxBuffer: 1 << 30 });
  if (r.status !== 0) throw new Error(`ffmpeg failed on ${clip}`);
  const frames = [];
  for (let off = 0; off + W * H * 4 <= r.stdout.length; off += W * H * 4) frames.push(new Uint8Array(r.stdout.subarray(off, off + W * H * 4)));
  return frames;
}

function syntheticFrames(count) {
  const img = samplePhoto(6);
  const frames = [];
  for (let i = 0; i < count; i++) {
    const s = 0.5 + 0.05 * Math.sin(i / 10), ang = 0.1 * Math.sin(i / 15);
    const a = s * Math.cos(ang), b = s * Math.sin(ang), cx = 350 + 20 * Math.sin(i / 8), cy = 650;
    frames.push(warpFrame(img, { a, b, tx: cx - (a * W / 2 - b * H / 2), ty: cy - (b * W / 2 + a * H / 2) }, W, H));
  }
  return frames;
}


async function benchWasm(frames) {
  const tracker = await createFaceTracker();
  const track = [], detect = [];
  tracker.reset();
  for (let rep = 0; rep < 2; rep++) {
    for (let i = 0; i < frames.length; i++) {
      const t0 = performance.now();
      const f = tracker.process(frames[i], W, H, i);
      const dt = performance.now() - t0;
      if (rep === 1 && f.mode === 'tracked') track.push(dt);
    }
  }
  for (let i = 0; i < Math.min(20, frames.length); i++) {
    tracker.reset();
    const t0 = performance.now();
    tracker.process(frames[i], W, H, i);
    detect.push(performance.now() - t0);
  }
  // EPnP alone, on the last tracked landmarks, through preallocated WASM buffers.
  const core = await loadCore();
  tracker.reset();
  let f;
  for (const fr of frames.slice(0, 5)) f = tracker.process(fr, W, H);
  const pts = core._malloc(136 * 4), out = core._malloc(11 * 4);
  core.HEAPF32.set(f.landmarks, pts >> 2);
  const epnp = [];
  for (let i = 0; i < 2000; i++) {
    const t0 = performance.now();
    core._au_solve_pose(pts, W, H, out);
    epnp.push(performance.now() - t0);
  }
  core._free(pts); core._free(out);
  // Aligned crop (core) and AU inference (onnxruntime-web, wasm backend, one thread).
  const regressor = await createAuRegressor({ threads: 1 });
  const floatRegressor = await createAuRegressor({ threads: 1, model: AU_MODEL_FLOAT_URL });
  const crop = [], au = [], auFloat = [];
  tracker.reset();
  for (let i = 0; i < frames.length; i++) {
    const t = await timeStages({ tracker, regressor, floatRegressor, cropSize: AU_INPUT_SIZE }, frames[i], W, H, i);
    if (t && i >= 5) { crop.push(t.crop); au.push(t.au); auFloat.push(t.auFloat); }
  }
  await regressor.dispose();
  await floatRegressor.dispose();
  tracker.dispose();
  return { track: stats(track), detectAndFit: stats(detect), epnp: stats(epnp), crop: stats(crop), au: stats(au), auFloat: stats(auFloat) };
}

function benchNative(frames) {
  const exe = join(ROOT, 'build', 'native', 'native_track');
  if (!existsSync(exe)) return null;
  const dir = mkdtempSync(join(tmpdir(), 'aumotion-bench-'));
  try {
    const raw = join(dir, 'f.rgba');
    writeFileSync(raw, Buffer.concat(frames.map((f) => Buffer.from(f))));
    const r = spawnSync(exe, [join(ROOT, 'models', 'sdm68.bin'), join(ROOT, 'models', 'face_detector.bin'), String(W), String(H), raw], { encoding: 'utf8', maxBuffer: 1 << 28 });
    const m = /([\d.]+) ms\/frame/.exec(r.stderr);
    const e = spawnSync(join(ROOT, 'build', 'native', 'epnp_test'), [], { encoding: 'utf8' });
    const us = /([\d.]+)\s*(?:us|µs)/.exec(e.stdout);
    return { processMean: m ? Number(m[1]) : null, epnpMs: us ? Number(us[1]) / 1000 : null };
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

const MIME = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.wasm': 'application/wasm', '.json': 'application/json' };

// Static server for the repository (cross-origin isolated, like the app's dev server) plus the
// bench frames at /frames.rgba. Loopback only.
function serve(frames) {
  const body = Buffer.concat(frames.map((f) => Buffer.from(f)));
  const server = createServer((req, res) => {
    const headers = { 'Cross-Origin-Opener-Policy': 'same-origin', 'Cross-Origin-Embedder-Policy': 'require-corp' };
    const path = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    if (path === '/frames.rgba') return res.writeHead(200, { ...headers, 'Content-Type': 'application/octet-stream' }).end(body);
    const file = normalize(join(ROOT, path));
    if (!file.startsWith(ROOT) || !existsSync(file) || statSync(file).isDirectory()) return res.writeHead(404, headers).end();
    res.writeHead(200, { ...headers, 'Content-Type': MIME[extname(file)] ?? 'application/octet-stream' }).end(readFileSync(file));
  });
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => resolve(server)));
}

async function benchChromium(frames) {
  if (!existsSync('/usr/bin/chromium')) return null;
  const { chromium } = await import('playwright-core');
  const server = await serve(frames);
  const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--no-sandbox', '--disable-background-networking', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'] });
  try {
    const out = {};
    for (const threads of [1, 2]) {
      const page = await browser.newPage();
      await page.goto(`http://127.0.0.1:${server.address().port}/tests/bench/browser-bench.html`);
      await page.waitForFunction(() => window.benchReady === true);
      out[threads] = await page.evaluate((o) => window.runBench(o), { width: W, height: H, count: frames.length, threads });
      await page.close();
    }
    return { version: browser.version(), ...out };
  } finally {
    await browser.close();
    server.close();
  }
}

const fmt = (v) => (v == null ? 'n/a' : v < 0.1 ? v.toFixed(4) : v.toFixed(2));

async function main() {
  const quick = process.argv.includes('--quick'); // smoke run: few synthetic frames, no report
  const sets = quick ? [{ name: 'synthetic', frames: syntheticFrames(12) }] : HAVE_SHARED && HAVE_FFMPEG
    ? CLIPS.map((c) => ({ name: c, frames: decodeScaled(c, 150) }))
    : [{ name: 'synthetic (sample6.jpg, pan/zoom/roll)', frames: syntheticFrames(120) }];
  const rows = [];
  for (const set of sets) {
    const wasm = await benchWasm(set.frames);
    const native = benchNative(set.frames);
    const browser = await benchChromium(set.frames);
    rows.push({ name: set.name, frames: set.frames.length, wasm, native, browser });
    console.log(set.name, JSON.stringify({ wasm, native, browser }));
  }
  const lines = [
    '# Benchmarks',
    '',
    `Generated by \`npm run bench\` (tests/bench/bench.js) on ${new Date().toISOString().slice(0, 10)}.`,
    `Machine: ${cpus().length} x ${cpus()[0]?.model ?? 'cpu'}; Node ${process.version}; frames 640x480 (letterboxed clips).`,
    '',
    '## Face tracker (SDM 5 stages + confidence + EPnP), per frame',
    '',
    '| clip | frames | WASM track median / p90 ms | WASM detect+fit median ms | native process mean ms | WASM EPnP median ms | native EPnP ms |',
    '|---|---|---|---|---|---|---|',
    ...rows.map((r) => `| ${r.name} | ${r.frames} | ${fmt(r.wasm.track.median)} / ${fmt(r.wasm.track.p90)} | ${fmt(r.wasm.detectAndFit.median)} | ${fmt(r.native?.processMean)} | ${fmt(r.wasm.epnp.median)} | ${fmt(r.native?.epnpMs)} |`),
    '',
    '## AU regressor (aligned 96 px crop in WASM, CNN in onnxruntime-web wasm, 1 thread, Node)',
    '',
    '| clip | crop median ms | AU int8 (shipped default) median / p90 ms | AU float32 median / p90 ms |',
    '|---|---|---|---|',
    ...rows.map((r) => `| ${r.name} | ${fmt(r.wasm.crop.median)} | ${fmt(r.wasm.au.median)} / ${fmt(r.wasm.au.p90)} | ${fmt(r.wasm.auFloat.median)} / ${fmt(r.wasm.auFloat.p90)} |`),
    '',
    '## The same stages in headless Chromium (WASM; onnxruntime-web with 1 and 2 threads, page cross-origin isolated)',
    '',
    '| clip | Chromium | track median ms | crop ms | AU int8 median ms (1 thr / 2 thr) | AU float32 median ms (1 thr / 2 thr) | cold load ms (1 thr) |',
    '|---|---|---|---|---|---|---|',
    ...rows.filter((r) => r.browser).map((r) => `| ${r.name} | ${r.browser.version} | ${fmt(r.browser[1].track.median)} | ${fmt(r.browser[1].crop.median)} | ${fmt(r.browser[1].au.median)} / ${fmt(r.browser[2].au.median)} | ${fmt(r.browser[1].auFloat.median)} / ${fmt(r.browser[2].auFloat.median)} | ${fmt(r.browser[1].coldLoadMs)} |`),
    '',
    '"track" = a frame tracked from the previous one (the steady state); "detect+fit" = the first',
    'frame or a frame after a loss (face detector on the frame downscaled to 320 px, then the fit).',
    'Native "process" averages all frames, including the first detection.',
    '',
  ];
  if (quick) return;
  writeFileSync(join(ROOT, 'docs', 'BENCHMARKS.md'), lines.join('\n'));
  console.log('wrote docs/BENCHMARKS.md');
}

main();
