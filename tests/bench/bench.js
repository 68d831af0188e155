#!/usr/bin/env node
// `npm run bench`: aumotion stage by stage against MediaPipe Face Landmarker, on the same frames.
//
//   Node (WASM) and native: the tracker and AU stages, as before.
//   Headless Chromium (tests/bench/browser-bench.{html,js}): each clip's frames are decoded once
//   (ffmpeg) and served as raw RGBA; one page per thread count times our whole process() and
//   MediaPipe's detectForVideo() on the same ImageData frames, interleaved in blocks, then our
//   stages one by one; fresh pages (new browser contexts, empty caches) measure cold start, bytes
//   downloaded and memory of each pipeline alone.
//
// Writes docs/BENCHMARKS.md (regenerated: never edit it by hand). `npm run bench -- --quick` is a
// smoke run: a few synthetic frames, every code path, no report (BENCH_DEBUG=1 prints the report
// and the raw cold-page results). It fails (exit 1) when a page errs or a pipeline finds no face.
// Without ../shared the clips and MediaPipe's model are absent: the bench runs on synthetic frames
// and the MediaPipe columns read "n/a (needs ../shared)".
import { spawnSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { cpus, loadavg, release, tmpdir, totalmem } from 'node:os';
import { join } from 'node:path';
import { gzipSync } from 'node:zlib';
import { createFaceTracker } from '../../web/src/faceTracker.js';
import { loadCore } from '../../web/src/core.js';
import { createAuRegressor, AU_INPUT_SIZE, AU_MODEL_FLOAT_URL } from '../../web/src/auRegressor.js';
import { ARKIT_SPLIT_AUS, AU_NAMES, arkitShapesOf } from '../../web/src/auNames.js';
import { ROOT, SHARED, HAVE_SHARED, HAVE_FFMPEG, faceFrames } from '../helpers/fixtures.js';
import { HAVE_CHROMIUM, CHROMIUM_ARGS, IMPORT_MAP, serveRepo, launchChromium } from '../helpers/browser.js';
import { stats, timeStages } from './stages.js';
import { loadClip, measureThroughput } from '../../web/src/node/throughput.js';
import { cliBenchMissing, cliTable, measureCliVsMediapipe, pythonMediapipeVersion } from './cli_vs_mediapipe.mjs';
import { auResponseSection, loadEval } from './auResponseSection.js';
import { buildBenchPage } from './builtBenchPage.js';
import { startWasmTrace } from './wasmCompileTrace.js';
import { GOAL_EXPORT_X, benchPageExport, pageExportSection } from './pageExport.js';

const W = 640, H = 480;
const CLIPS = [
  'liveportrait_driving--d0.mp4', 'pyfeat_testdata--single_face.mp4', 'spectre_mead--M003_level_1_happy_024.mp4',
  'sadtalker_ref--WDA_AlexandriaOcasioCortez_000.mp4',
];
const QUICK = process.argv.includes('--quick');
const MAX_FRAMES = QUICK ? 12 : 150; // per clip
const COLD_REPS = QUICK ? 1 : 5; // fresh pages per pipeline (median)
const PASSES = QUICK ? 1 : 2; // timed passes over each clip per page
const COLD_FRAMES = QUICK ? 4 : 30; // frames after the first, before the memory reading
const BLOCK = 10; // frames per pipeline turn in the interleaved timing
// ours/MediaPipe goals, issue 15 ("speed at the floor"; issue 7's were 0.5x and 1x)
const GOAL_FRAME = 0.15, GOAL_COLD = 0.5;
const GOAL_DETECT_MS = 3; // the CNN detector per 640x480 frame, 1 thread (issues 13 and 15)
const TEACHER = join(SHARED, 'teacher', 'face_landmarker.task');
const HAVE_MP = HAVE_SHARED && existsSync(TEACHER);
const NA_MP = 'n/a (needs ../shared)';
const DEFAULT_AVATAR = join(ROOT, 'public', 'avatars', 'aumotion-head.glb');
const HAVE_RIG = existsSync(join(ROOT, 'web', 'src', 'avatarRig.js'));
// Browser flag: performance.memory is not rounded.
const MEMORY_ARGS = ['--enable-precise-memory-info'];

// ---------------------------------------------------------------------------------------------
// Frames


/** The bench's clip: sample6's face moving a little more and more slowly than the tests' clip. */
const syntheticFrames = (count) => faceFrames(count, { width: W, height: H, scale: [0.05, 10], turn: [0.1, 15], pan: [20, 8] });

// ---------------------------------------------------------------------------------------------
// Node (WASM) and native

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
    const us = /([\d.]+)\s*(?:us|µs)/.exec(e.stdout ?? '');
    return { processMean: m ? Number(m[1]) : null, epnpMs: us ? Number(us[1]) / 1000 : null };
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

// ---------------------------------------------------------------------------------------------
// Chromium

function benchPage() {
  const importMap = {
    imports: {
      ...IMPORT_MAP.imports,
      '@mediapipe/tasks-vision': '/node_modules/@mediapipe/tasks-vision/vision_bundle.mjs',
    },
  };
  return readFileSync(join(ROOT, 'tests', 'bench', 'browser-bench.html'), 'utf8').replace('__IMPORT_MAP__', JSON.stringify(importMap));
}

// Bytes a pipeline downloads: everything its page fetched but the bench's own page, module and frames
// (for the production build of the page: its HTML and entry chunk, added when it is built).
const builtScaffold = new Set();
const SCAFFOLD = (path) => path.startsWith('/tests/') || path.startsWith('/bench/') || builtScaffold.has(path);
const gzipCache = new Map();
function downloads(served, routes) {
  const files = [];
  for (const { path, status, bytes } of served) {
    if (status !== 200 || SCAFFOLD(path)) continue;
    if (!gzipCache.has(path)) {
      const body = routes[path]?.body ?? routes[path] ?? readFileSync(join(ROOT, path));
      gzipCache.set(path, gzipSync(body, { level: 6 }).length);
    }
    files.push({ path, bytes, gzip: gzipCache.get(path) });
  }
  return { bytes: files.reduce((a, f) => a + f.bytes, 0), gzip: files.reduce((a, f) => a + f.gzip, 0), files };
}

async function benchChromium(sets) {
  if (!HAVE_CHROMIUM) return null;
  const frameBytes = (frames) => Buffer.concat(frames.map((f) => Buffer.from(f.buffer, f.byteOffset, f.byteLength)));
  const cold = sets[0].frames;
  const routes = {
    '/tests/bench/browser-bench.html': { body: Buffer.from(benchPage()), type: 'text/html' },
    '/bench/frame0.rgba': frameBytes(cold.slice(0, 1)),
    '/bench/cold.rgba': frameBytes(Array.from({ length: COLD_FRAMES }, (_, i) => cold[(i + 1) % cold.length])),
  };
  sets.forEach((s, k) => { routes[`/bench/frames/${k}.rgba`] = frameBytes(s.frames); });
  if (HAVE_MP) routes['/shared/face_landmarker.task'] = readFileSync(TEACHER);
  // The same page built by vite as the app ships (one chunk per pipeline), for the cold start.
  const built = await buildBenchPage(benchPage());
  Object.assign(routes, built.routes);
  for (const path of built.scaffold) builtScaffold.add(path);
  let avatar = null;
  if (HAVE_RIG && existsSync(DEFAULT_AVATAR)) avatar = { url: '/public/avatars/aumotion-head.glb', label: 'public/avatars/aumotion-head.glb' };
  const server = await serveRepo(routes);
  const browser = await launchChromium(MEMORY_ARGS);
  const errors = [], outside = new Map(); // request -> the pages that made it
  const open = async (query, label, { trace = false, production = false } = {}) => {
    const context = await browser.newContext(); // its own empty HTTP and code caches
    // Nothing leaves the machine: requests to other hosts are aborted and listed in the report.
    await context.route((url) => url.hostname !== '127.0.0.1', (route) => {
      const key = `${route.request().method()} ${route.request().url()}`;
      outside.set(key, new Set([...(outside.get(key) ?? []), label]));
      return route.abort();
    });
    const page = await context.newPage();
    page.on('pageerror', (e) => errors.push(String(e.message ?? e)));
    page.on('console', (m) => { if (m.type() === 'error' && !/^INFO:|ERR_FAILED|ERR_BLOCKED/.test(m.text())) errors.push(m.text()); });
    page.on('requestfailed', (r) => { if (new URL(r.url()).hostname === '127.0.0.1') errors.push(`request failed: ${r.url()} (${r.failure()?.errorText})`); });
    const from = server.responses.length;
    const tracing = trace ? await startWasmTrace(page) : null;
    await page.goto(server.url(`${production ? built.page : '/tests/bench/browser-bench.html'}${query}`));
    return { context, page, tracing, served: () => server.responses.slice(from) };
  };
  const coldPage = async (pipeline, threads, { production = false, trace = false } = {}) => {
    const q = new URLSearchParams({ mode: pipeline ? 'cold' : 'baseline', w: W, h: H, frames: COLD_FRAMES });
    if (pipeline) q.set('pipeline', pipeline);
    if (threads) q.set('threads', threads);
    if (pipeline === 'mediapipe') q.set('model', '/shared/face_landmarker.task');
    const { context, page, served, tracing } = await open(`?${q}`, pipeline === 'mediapipe' ? 'MediaPipe' : pipeline ? 'ours' : 'baseline', { trace, production });
    try {
      await page.waitForFunction(() => window.benchResult !== undefined, null, { timeout: 180000 });
      const r = await page.evaluate(() => window.benchResult);
      if (r.error) throw new Error(`cold page ${pipeline}: ${r.error}`);
      return { ...r, download: downloads(served(), routes), compile: tracing ? await tracing.stop() : undefined };
    } finally {
      await context.close();
    }
  };
  try {
    const baseline = await coldPage(null); // also warms the browser up
    const coldRuns = { ours1: [], ours2: [], mediapipe: [], oursBuilt: [], mediapipeBuilt: [] };
    const defaultRun = await coldPage('ours', null); // the pipeline's default thread count
    for (let rep = 0; rep < COLD_REPS; rep++) {
      coldRuns.ours1.push(await coldPage('ours', 1));
      if (HAVE_MP) coldRuns.mediapipe.push(await coldPage('mediapipe'));
      coldRuns.ours2.push(await coldPage('ours', 2));
      coldRuns.oursBuilt.push(await coldPage('ours', 1, { production: true }));
      if (HAVE_MP) coldRuns.mediapipeBuilt.push(await coldPage('mediapipe', null, { production: true }));
    }
    // One more load of each production page, traced (tracing slows it: not in the medians): what V8's
    // WebAssembly compilers did before the first frame.
    const compile = { ours: (await coldPage('ours', 1, { production: true, trace: true })).compile };
    if (HAVE_MP) compile.mediapipe = (await coldPage('mediapipe', null, { production: true, trace: true })).compile;
    const timing = [];
    for (let k = 0; k < sets.length; k++) {
      const perThreads = {};
      for (const threads of [1, 2]) {
        const { context, page } = await open('', 'ours + MediaPipe timing');
        try {
          await page.waitForFunction(() => window.benchReady === true);
          perThreads[threads] = await page.evaluate((o) => window.runTiming(o), {
            w: W, h: H, count: sets[k].frames.length, threads, fps: sets[k].fps, frames: `/bench/frames/${k}.rgba`, block: BLOCK, passes: PASSES,
            warmup: QUICK ? 4 : 20, detectFrames: QUICK ? 3 : 15,
            model: HAVE_MP ? '/shared/face_landmarker.task' : null, avatar: threads === 1 ? avatar?.url ?? null : null,
          });
        } finally {
          await context.close();
        }
        const t = perThreads[threads];
        const rig = t.stages.rig ? `, rig ${t.stages.rig.error ?? `${fmt(t.stages.rig.median)} ms`}` : '';
        console.log(`  chromium ${sets[k].name} ${threads} thr: ours ${fmt(t.ours.median)} ms, MediaPipe ${fmt(t.mediapipe?.median)} ms (track ${fmt(t.stages.track.median)}, crop ${fmt(t.stages.crop.median)}, AU ${fmt(t.stages.au.median)}, detect ${fmt(t.stages.detect.median)}, CNN detect ${fmt(t.stages.cnnDetect?.median)}, CNN detect+acquire ${fmt(t.stages.cnnAcquire?.median)}${rig})`);
      }
      timing.push(perThreads);
    }
    return { version: browser.version(), baseline, defaultRun, coldRuns, compile, timing, avatar, errors: [...new Set(errors)], outside: [...outside].map(([request, pages]) => ({ request, pages: [...pages] })) };
  } finally {
    await browser.close();
    server.close();
  }
}

// ---------------------------------------------------------------------------------------------
// Agreement with MediaPipe (the mapping of models/au/aus.py and the pose of models/au/teacher.py)

// The AUs ARKit splits are the mean of MediaPipe's Left and Right (as aus.py maps them in training);
// MediaPipe's Left is the subject's own left like ours (aus.py TEACHER_LR_IS_IMAGE_SIDE = False): no swap.

function mediapipeAus(scores, names) {
  const at = new Map(names.map((n, i) => [n, i]));
  const get = (n) => {
    if (!at.has(n)) throw new Error(`MediaPipe has no blendshape "${n}"`);
    return scores[at.get(n)];
  };
  return AU_NAMES.map((au) => {
    const shapes = arkitShapesOf(au);
    return Math.min(1, Math.max(0, shapes.reduce((sum, n) => sum + get(n), 0) / shapes.length));
  });
}

const det3 = (m) => m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);

/** Nearest rotation (polar factor U V^T of the SVD, as teacher.py _orthonormal) by Newton's iteration. */
function orthonormal(R) {
  let X = R.map((r) => [...r]);
  for (let it = 0; it < 50; it++) {
    const d = det3(X);
    // inverse transpose = cofactor matrix / det
    const C = [
      [X[1][1] * X[2][2] - X[1][2] * X[2][1], X[1][2] * X[2][0] - X[1][0] * X[2][2], X[1][0] * X[2][1] - X[1][1] * X[2][0]],
      [X[0][2] * X[2][1] - X[0][1] * X[2][2], X[0][0] * X[2][2] - X[0][2] * X[2][0], X[0][1] * X[2][0] - X[0][0] * X[2][1]],
      [X[0][1] * X[1][2] - X[0][2] * X[1][1], X[0][2] * X[1][0] - X[0][0] * X[1][2], X[0][0] * X[1][1] - X[0][1] * X[1][0]],
    ];
    let change = 0;
    const N = X.map((row, i) => row.map((v, j) => { const n = 0.5 * (v + C[i][j] / d); change = Math.max(change, Math.abs(n - v)); return n; }));
    X = N;
    if (change < 1e-12) break;
  }
  return X;
}

/** teacher.py matrix_to_yaw_pitch_roll (= wasm/src/epnp.cpp matrixToYawPitchRoll), degrees. */
function matrixToYawPitchRoll(R) {
  const s = Math.min(1, Math.max(-1, -R[1][2]));
  let yaw, roll;
  if (Math.abs(s) < 0.9999999) {
    yaw = Math.atan2(R[0][2], R[2][2]);
    roll = Math.atan2(R[1][0], R[1][1]);
  } else {
    yaw = Math.atan2(-R[2][0], R[0][0]);
    roll = 0;
  }
  const deg = 180 / Math.PI;
  return [yaw * deg, -Math.asin(s) * deg, roll * deg];
}

/** MediaPipe's facial transformation matrix (Matrix.data is column-major) -> yaw, pitch, roll. */
function mediapipeYawPitchRoll({ matrix, rows, columns }) {
  if (rows !== 4 || columns !== 4) throw new Error(`MediaPipe matrix is ${rows}x${columns}`);
  const R = [0, 1, 2].map((r) => [0, 1, 2].map((c) => matrix[c * 4 + r]));
  if (!(det3(R) > 0)) return null; // a reflection: teacher.py flips an axis; never seen, skipped
  return matrixToYawPitchRoll(orthonormal(R));
}

function pearson(a, b) {
  const n = a.length, ma = a.reduce((s, v) => s + v, 0) / n, mb = b.reduce((s, v) => s + v, 0) / n;
  let sab = 0, saa = 0, sbb = 0;
  for (let i = 0; i < n; i++) { sab += (a[i] - ma) * (b[i] - mb); saa += (a[i] - ma) ** 2; sbb += (b[i] - mb) ** 2; }
  return saa > 0 && sbb > 0 ? sab / Math.sqrt(saa * sbb) : null;
}
const sd = (a) => { const m = a.reduce((s, v) => s + v, 0) / a.length; return Math.sqrt(a.reduce((s, v) => s + (v - m) ** 2, 0) / a.length); };
const mean = (a) => (a.length ? a.reduce((s, v) => s + v, 0) / a.length : null);
const ACTIVE_SD = 0.02; // an AU enters the mean r only where MediaPipe's value moves (sd over the clip)

/** Per-frame pairs where both found a face: ours (smoothed product output and raw), MediaPipe. */
function pairs(t) {
  const out = [];
  if (!t.mpOut) return out;
  for (let i = 0; i < t.n; i++) {
    const o = t.oursOut[i], m = t.mpOut[i];
    if (!o?.aus || !t.raw[i] || !m?.face) continue;
    out.push({ ours: o.aus, raw: t.raw[i], mp: mediapipeAus(m.scores, t.mpNames), oursYpr: o.ypr, mpYpr: mediapipeYawPitchRoll(m) });
  }
  return out;
}

function agreement(ps) {
  if (!ps.length) return null;
  const perAu = AU_NAMES.map((_, k) => {
    const mp = ps.map((p) => p.mp[k]), ours = ps.map((p) => p.ours[k]), raw = ps.map((p) => p.raw[k]);
    return {
      mae: mean(ps.map((p) => Math.abs(p.ours[k] - p.mp[k]))), maeRaw: mean(ps.map((p) => Math.abs(p.raw[k] - p.mp[k]))),
      r: pearson(ours, mp), rRaw: pearson(raw, mp), mpSd: sd(mp), mpMean: mean(mp), oursMean: mean(ours),
    };
  });
  const active = perAu.filter((a) => a.mpSd >= ACTIVE_SD && a.r != null);
  const activeRaw = perAu.filter((a) => a.mpSd >= ACTIVE_SD && a.rRaw != null);
  const poses = ps.filter((p) => p.oursYpr && p.mpYpr);
  const angle = (j) => (poses.length ? mean(poses.map((p) => Math.abs(p.oursYpr[j] - p.mpYpr[j]))) : null);
  const bias = (j) => (poses.length ? mean(poses.map((p) => p.oursYpr[j] - p.mpYpr[j])) : null);
  return {
    frames: ps.length, poseFrames: poses.length, perAu,
    mae: mean(perAu.map((a) => a.mae)), maeRaw: mean(perAu.map((a) => a.maeRaw)),
    r: mean(active.map((a) => a.r)), rRaw: mean(activeRaw.map((a) => a.rRaw)), activeAus: active.length,
    yaw: angle(0), pitch: angle(1), roll: angle(2), yawBias: bias(0), pitchBias: bias(1), rollBias: bias(2),
  };
}

// ---------------------------------------------------------------------------------------------
// Report

const fmt = (v, d) => (v == null || Number.isNaN(v) ? 'n/a' : d != null ? v.toFixed(d) : Math.abs(v) < 0.1 ? v.toFixed(4) : v.toFixed(2));
const fmtRatio = (v) => (v == null ? 'n/a' : `${v.toFixed(2)}×`);
const MB = (b) => (b == null ? 'n/a' : Math.abs(b) >= 2 ** 20 / 10 ? `${(b / 2 ** 20).toFixed(1)} MB` : `${(b / 1024).toFixed(1)} KB`);
const median = (xs) => { const s = xs.filter((v) => v != null).sort((a, b) => a - b); return s.length ? s[s.length >> 1] : null; };
const fps = (s) => (s?.mean ? 1000 / s.mean : null);
const pkgVersion = (name) => { try { return JSON.parse(readFileSync(join(ROOT, 'node_modules', name, 'package.json'), 'utf8')).version; } catch { return 'not installed'; } };

function coldSummary(runs, baseline) {
  if (!runs?.length) return null;
  const first = runs[0];
  const memOf = (r) => r.heapPeak + r.wasm;
  // The timeline of the median load: when the code was in, when the biggest file was in.
  const mid = [...runs].sort((a, b) => a.marks.firstFrame - b.marks.firstFrame)[runs.length >> 1];
  const own = mid.resources.filter((e) => !SCAFFOLD(e.path));
  const code = own.filter((e) => /\.m?js$/.test(e.path));
  const sizes = new Map(first.download.files.map((f) => [f.path, f.bytes]));
  const biggest = [...own].sort((a, b) => (sizes.get(b.path) ?? 0) - (sizes.get(a.path) ?? 0))[0];
  return {
    reps: runs.length, faces: runs.filter((r) => r.face).length,
    coldMs: median(runs.map((r) => r.marks.firstFrame)), readyMs: median(runs.map((r) => r.marks.ready)),
    timeline: {
      module: mid.marks.module, codeIn: code.length ? Math.max(...code.map((e) => e.end)) : null,
      lastDownload: own.length ? Math.max(...own.map((e) => e.end)) : null,
      biggest: biggest ? { path: biggest.path, start: biggest.start, end: biggest.end, bytes: sizes.get(biggest.path) } : null,
      ready: mid.marks.ready, firstFrame: mid.marks.firstFrame,
      onnxEnd: own.find((e) => e.path.endsWith('.onnx'))?.end ?? null,
    },
    bytes: first.download.bytes, gzip: first.download.gzip, files: first.download.files,
    memory: median(runs.map((r) => memOf(r) - memOf(baseline))), wasm: median(runs.map((r) => r.wasm)),
    heapPeak: median(runs.map((r) => r.heapPeak - baseline.heapPeak)), heapMethod: first.heapMethod,
  };
}

/** One line: what happened when, in the median cold load. */
function timelineText(c) {
  const t = c.timeline, ms = (v) => `${fmt(v, 0)} ms`;
  const parts = [`bench module running at ${ms(t.module)}`];
  if (t.codeIn != null) parts.push(`all its JS in at ${ms(t.codeIn)}`);
  if (t.biggest) parts.push(`\`${t.biggest.path.split('/').pop()}\` (${MB(t.biggest.bytes)}) fetched ${ms(t.biggest.start)}–${ms(t.biggest.end)}`);
  if (t.lastDownload != null) parts.push(`last download done at ${ms(t.lastDownload)}`);
  parts.push(`models ready at ${ms(t.ready)} (${ms(t.ready - t.lastDownload)} after the last download: compile and initialise)`);
  parts.push(`first frame out at ${ms(t.firstFrame)} (${ms(t.firstFrame - t.ready)} for it)`);
  return parts.join(', ');
}

// Where our whole frame goes. process() reports its own stage times (frame.ms: track, then crop +
// AU + 1€ filter), measured inside the whole-frame pass; without them, the stages timed alone.
function profile(t) {
  const whole = t.ours.median;
  let parts;
  if (t.inProcess) {
    parts = [
      { key: 'track', label: 'SDM track (frame upload, grey pyramid, HOG + 5 regressions, confidence, EPnP)', ms: t.inProcess.track.median },
      { key: 'au', label: 'crop + AU CNN int8 (onnxruntime-web) + 1€ filter', ms: t.inProcess.au.median },
    ];
  } else {
    parts = [
      { key: 'track', label: 'SDM track (timed alone)', ms: t.stages.track.median },
      { key: 'au', label: 'AU CNN int8 (onnxruntime-web, timed alone)', ms: t.stages.au.median },
      { key: 'crop', label: 'aligned crop (timed alone)', ms: t.stages.crop.median },
    ];
  }
  parts = parts.filter((p) => p.ms != null);
  const sum = parts.reduce((a, p) => a + p.ms, 0);
  if (whole != null) parts.push({ key: 'other', label: 'the rest of process() (whole minus its stages)', ms: Math.max(0, whole - sum) });
  parts.sort((a, b) => b.ms - a.ms);
  return { parts, whole, inProcess: !!t.inProcess };
}

// What would make a stage faster: fixed prose, the numbers come from the run.
const FIX = {
  track: (ms, share) => `**SDM tracking** (${fmt(ms)} ms, ${share}% of the frame; goal ≤ 2 ms): per tracked frame the core converts to grey and builds the pyramid only around the previous face (its landmark box plus \`trackingRegionMargin\`, 0.8 outer-eye distances; the whole frame only when a fit leaves that region), then each of the 5 stages resamples 68 HOG patches (18×18 bilinear samples each, four at a time with WASM SIMD) and applies its regression (8,704 features × rank 48, int8 weights × 14-bit features summed in int32 with \`i32x4.dot_i16x8_s\`, the weights kept as int8 in memory and widened in registers: 2.1 MB read a fit). Per fit in WASM under Node on the liveportrait d0 clip (2026-12-25, a host as loaded as this run's; minimum over 30 passes, builds alternated): HOG 1.9 ms, the regressions 0.34 ms (0.56 ms with the weights stored as int16). In an instrumented build the HOG splits into the resampling (about 40 %), the vote scatter (about 30 %), the gradients (about 25 %) and the normalisation. Next: the votes. A version that sums a row's samples into its 4 cells along x in one SIMD vector (the window's weights are separable), in two banks by the sample's parity so that updates to one bin do not chain, measured 1.92 → 1.79 ms for the HOG of a fit (features within 1e-7 of today's, SIMD = scalar); it sums in another order, so the confidence head must be retrained with it (\`train_sdm.py --retrain-confidence\`) and the gated recall re-measured. Keeping today's order but dealing the votes out cell by cell in turn (each bin still sums its votes in sample order: the same bits) took 20 % off the HOG of one fixed set of patches, but on tracked frames it was slower in all 8 alternated runs (a tracked frame's HOG 3.1–4.1 ms against 2.1–3.6 ms, a loaded host; 2026-12-25), so it was not kept: the vote's cost is its instructions, not chained updates. Acceptance = the track median here at ≤ 2 ms with tests/core-parity.test.js (SIMD = scalar) and the NME tests unchanged.`,
  au: (ms, share) => `**AU stage** (${fmt(ms)} ms, ${share}% of the frame; the int8 CNN in onnxruntime-web, timed alone at the figures in the stage table). Its time is set by the net's channel counts more than by its multiply-adds (\`python3 models/au/time_arch.py\` times candidate architectures in onnxruntime-web before training: the 24-channel layers at 24×24 px cost the most); a narrower net must keep the AU tables of models/MODEL_CARD_au24.md. Beyond that: run the AU model in a worker on frame n while the tracker works on frame n+1 (the crop is 27 KB to post), so it overlaps tracking instead of adding to it.`,
  crop: (ms, share) => `**Aligned crop** (${fmt(ms)} ms, ${share}% of the frame): fix: sample the 96 px crop straight from the frame (one bilinear pass) if it uses an intermediate.`,
  other: (ms, share) => `**process() beyond its stages** (${fmt(ms)} ms, ${share}% of the frame): JS glue and the async hop of the AU call. Fix: if it stays above 0.5 ms on a quiet machine, record a Chromium CPU profile of process() (CDP \`Profiler.start\` on this page) and remove what it shows.`,
};

function analysis(rows, cold, chromium) {
  const out = ['## Analysis (generated from the numbers above)', ''];
  if (!chromium) return [...out, 'No Chromium: no comparison.', ''];
  const runs = [];
  for (const r of rows) for (const th of [1, 2]) { const t = r.timing[th]; if (t) runs.push({ name: r.name, threads: th, ratio: t.mediapipe?.median ? t.ours.median / t.mediapipe.median : null, paired: t.pairedRatio, t }); }
  const compared = runs.every((x) => x.ratio != null);
  const range = (xs) => {
    if (!xs.length) return 'n/a';
    const lo = fmtRatio(Math.min(...xs)), hi = fmtRatio(Math.max(...xs));
    return lo === hi ? lo : `${lo}–${hi}`;
  };
  const miss = compared ? runs.filter((x) => x.ratio > GOAL_FRAME && x.paired > GOAL_FRAME) : [];
  const unsure = compared ? runs.filter((x) => (x.ratio > GOAL_FRAME) !== (x.paired > GOAL_FRAME)) : [];
  if (!compared) out.push(`MediaPipe ${NA_MP}: no comparison, no goal verdict; our own profile follows.`);
  else out.push(`**Whole frame** (goal: ours ≤ ${GOAL_FRAME}× MediaPipe): ours/MediaPipe is ${range(runs.filter((x) => x.threads === 1).map((x) => x.ratio))} with 1 thread and ${range(runs.filter((x) => x.threads === 2).map((x) => x.ratio))} with 2 threads over ${rows.length} clip(s) ` +
    `(paired per block: ${range(runs.map((x) => x.paired))}); ` +
    `of ${runs.length} runs (clip × thread count) the goal is met in ${runs.length - miss.length - unsure.length}, missed in ${miss.length}${miss.length ? ` (${miss.map((x) => `${x.name} ${x.threads} thr ${fmtRatio(x.ratio)}, paired ${fmtRatio(x.paired)}`).join('; ')})` : ''}, undecided in ${unsure.length}.` +
    (unsure.length ? ` Undecided (the ratio of medians and the paired ratio disagree, i.e. machine load): ${unsure.map((x) => `${x.name} ${x.threads} thr ${fmtRatio(x.ratio)} / paired ${fmtRatio(x.paired)}`).join('; ')}.` : ''));
  out.push('');
  const two = runs.filter((x) => x.threads === 2), one = runs.filter((x) => x.threads === 1);
  if (two.length && one.length) {
    const avg = (xs, f) => mean(xs.map(f).filter((v) => v != null));
    const dAu = avg(two, (x) => x.t.stages.au.median) - avg(one, (x) => x.t.stages.au.median);
    const dWhole = avg(two, (x) => x.t.ours.median) - avg(one, (x) => x.t.ours.median);
    const dTrack = avg(two, (x) => x.t.inProcess?.track.median) - avg(one, (x) => x.t.inProcess?.track.median);
    const sg = (v) => (v == null || Number.isNaN(v) ? 'n/a' : `${v <= 0 ? '−' : '+'}${fmt(Math.abs(v), 2)}`);
    const def = cold.defaultWorkers;
    out.push(`**Threads** (mean over the clips, 2 threads minus 1): the AU stage timed alone ${sg(dAu)} ms; the whole frame ${sg(dWhole)} ms; the tracker inside process(), which is single-threaded, ${sg(dTrack)} ms. ` +
      (dWhole > 0.5 && dWhole > 0.1 * avg(one, (x) => x.t.ours.median)
        ? `On this machine (${chromium.timing[0]?.[2]?.hardwareConcurrency ?? '?'} logical cores, shared with other work) the second onnxruntime-web thread costs more than it saves: the frame gets slower, the single-threaded tracker included (likely its worker competing with the main thread for the cores). ` +
          (def != null ? `The pipeline's default started ${def} worker(s) here (${def ? `${def + 1} threads` : '1 thread'}). ` : '') +
          (def ? 'Fix (issue-sized, web/src/auRegressor.js): default to 1 thread unless `navigator.hardwareConcurrency` ≥ 4, and keep this bench as the acceptance (whole frame 2 thr ≤ 1 thr on a 4-core machine before allowing threads there).' : 'The default already uses 1 thread here.')
        : 'The second thread neither helps nor hurts much here.'));
    out.push('');
  }
  // Misses that only the second thread causes: the same clip meets the goal with 1 thread.
  const oneOf = (x) => runs.find((y) => y.name === x.name && y.threads === 1);
  const threadMiss = miss.length > 0 && miss.every((x) => x.threads === 2 && oneOf(x)?.ratio <= GOAL_FRAME);
  if (threadMiss) {
    const avg = (xs, f) => mean(xs.map(f).filter((v) => v != null));
    const ones = miss.map(oneOf);
    const pair = (f) => `${fmt(avg(miss, f), 2)} vs ${fmt(avg(ones, f), 2)} ms`;
    const dT = avg(miss, (x) => x.t.inProcess?.track.median) - avg(ones, (x) => x.t.inProcess?.track.median);
    const dA = avg(miss, (x) => x.t.inProcess?.au.median) - avg(ones, (x) => x.t.inProcess?.au.median);
    out.push(`The ${miss.length === 1 ? 'miss is a 2-thread run of a clip' : `${miss.length} misses are 2-thread runs of clips`} whose 1-thread run meets the goal (${ones.map((x) => `${x.name} ${fmtRatio(x.ratio)}`).join('; ')}). On ${miss.length === 1 ? 'that clip' : 'those clips'}, 2 threads vs 1: whole frame ${pair((x) => x.t.ours.median)}, the tracker inside process() ${pair((x) => x.t.inProcess?.track.median)}, crop + AU + 1€ filter ${pair((x) => x.t.inProcess?.au.median)}. ` +
      `${dT > 0 && dA > 0 ? `Both stages slow down, ${dT >= dA ? 'the single-threaded tracker' : 'the AU stage'} the most` : dT > dA ? 'The slowdown is in the tracker, which does not use onnxruntime-web\'s threads at all' : 'The slowdown is in the AU stage'}, so the second thread, not a stage's own cost, is what misses: the fix is the thread default (**Threads** above)${one.every((x) => x.ratio <= GOAL_FRAME) ? '; with 1 thread the goal is met on every clip here' : ''}. The profile below is of the 1-thread runs, for the next gain.`);
    out.push('');
  }
  // Profile: the dominant stage over the misses (or over all runs; the 1-thread runs when threads cause the misses).
  const focus = threadMiss ? one : miss.length ? miss : runs;
  const totals = new Map();
  for (const x of focus) for (const p of profile(x.t).parts) totals.set(p.key, { label: p.label, ms: (totals.get(p.key)?.ms ?? 0) + p.ms / focus.length });
  const wholeMean = mean(focus.map((x) => x.t.ours.median));
  const ranked = [...totals.entries()].sort((a, b) => b[1].ms - a[1].ms);
  if (ranked.length) {
    const [key, top] = ranked[0];
    const share = Math.round((100 * top.ms) / wholeMean);
    const how = focus.every((x) => x.t.inProcess) ? 'the stage times process() itself reports (frame.ms) in the whole-frame pass' : 'stages timed alone on the same page';
    out.push(`Profile (${threadMiss ? 'the 1-thread runs' : miss.length ? 'the runs that miss the goal' : 'all runs'}; mean of the per-run medians; ${how}): whole frame ${fmt(wholeMean)} ms; ${ranked.map(([, p]) => `${p.label} ${fmt(p.ms, 2)} ms`).join(', ')}. ` +
      `The largest stage is ${top.label}, ${share}% of the frame.`);
    out.push('');
    const mpMean = compared ? mean(focus.map((x) => x.t.mediapipe.median)) : null;
    if (!compared) out.push('What would make it faster:');
    else out.push(miss.length && !threadMiss
      ? `To meet the goal the frame must drop to ${fmt(GOAL_FRAME * mpMean)} ms (${GOAL_FRAME}× MediaPipe's ${fmt(mpMean)} ms), ${fmt(wholeMean - GOAL_FRAME * mpMean)} ms less. What would fix it:`
      : `${threadMiss ? 'With 1 thread, the' : 'The'} goal holds with ${fmt(GOAL_FRAME * mpMean - wholeMean)} ms to spare (${GOAL_FRAME}× MediaPipe's ${fmt(mpMean)} ms = ${fmt(GOAL_FRAME * mpMean)} ms). The next gain, if one is wanted:`);
    out.push('');
    out.push(`- ${FIX[key](top.ms, share)}`);
    if (ranked[1] && ranked[1][1].ms > 0.2 * wholeMean) out.push(`- ${FIX[ranked[1][0]](ranked[1][1].ms, Math.round((100 * ranked[1][1].ms) / wholeMean))}`);
    out.push('');
  }
  // Detection: not in the median, but the first frame and every re-acquisition pay it. The pipeline
  // runs the CNN detector then the fit (acquire); Haar + fit only for grey frames or detector: false.
  const stageMean = (name) => mean(rows.map((r) => r.timing[1]?.stages[name]?.median).filter((v) => v != null));
  const cnn = stageMean('cnnDetect'), acquire = stageMean('cnnAcquire'), haar = stageMean('detect');
  const mpMed = mean(rows.map((r) => r.timing[1]?.mediapipe?.median).filter((v) => v != null));
  if (cnn != null && acquire != null && mpMed != null) {
    out.push(`**Detection** (the first frame and each re-acquisition; not in the medians): the CNN detector ${fmt(cnn)} ms ` +
      `(goal ≤ ${GOAL_DETECT_MS} ms: ${cnn <= GOAL_DETECT_MS ? 'met' : 'missed'}); with the fit that follows, ${fmt(acquire)} ms, ` +
      `${fmtRatio(acquire / mpMed)} MediaPipe's median frame: ${acquire <= GOAL_FRAME * mpMed ? 'within the per-frame goal even then' : 'such a frame alone misses the per-frame goal'}. ` +
      (haar != null ? `Haar + fit, the path for grey frames only: ${fmt(haar)} ms. ` : '') +
      (cnn > GOAL_DETECT_MS ? 'Next: time its parts here (`FaceDetector.lastMs`: prepare, inference, decode, the refinement pass for small or rolled faces) and cut the largest.' : ''));
    out.push('');
  }
  // Cold start.
  const c = cold.ours1, m = cold.mediapipe;
  if (c && m) {
    const r1 = c.coldMs / m.coldMs;
    const big = [...c.files].sort((a, b) => b.bytes - a.bytes)[0];
    out.push(`**Cold start** (goal: ours ≤ ${GOAL_COLD}× MediaPipe's): ${fmt(c.coldMs, 0)} ms vs ${fmt(m.coldMs, 0)} ms, ${fmtRatio(r1)}: ${r1 <= GOAL_COLD ? 'met' : 'missed'}` +
      (cold.ours2 ? ` (2 threads: ${fmt(cold.ours2.coldMs, 0)} ms, ${fmtRatio(cold.ours2.coldMs / m.coldMs)})` : '') + '. ' +
      `Ours downloads ${MB(c.bytes)} (${MB(c.gzip)} gzipped) against MediaPipe's ${MB(m.bytes)} (${MB(m.gzip)}); the largest file is \`${big.path}\` (${MB(big.bytes)}, ${Math.round((100 * big.bytes) / c.bytes)}% of ours).`);
    out.push('');
    const cb = cold.oursBuilt, mb = cold.mediapipeBuilt;
    if (cb && mb) {
      out.push(`Built by vite as the app ships, both pages: ${fmt(cb.coldMs, 0)} ms vs ${fmt(mb.coldMs, 0)} ms, ${fmtRatio(cb.coldMs / mb.coldMs)}: ${cb.coldMs / mb.coldMs <= GOAL_COLD ? 'met' : 'missed'}. ` +
        `Our JS is in at ${fmt(cb.timeline.codeIn, 0)} ms (source modules: ${fmt(c.timeline.codeIn, 0)} ms), models ready at ${fmt(cb.timeline.ready, 0)} ms, ${fmt(cb.timeline.ready - cb.timeline.lastDownload, 0)} ms after the last download.`);
      out.push('');
    }
    const t = c.timeline, mt = m.timeline;
    const ortBig = t.biggest && /ort-wasm/.test(t.biggest.path);
    if (r1 > GOAL_COLD || ortBig) {
      out.push(`Where ours spends it (median load): ${t.biggest ? `the biggest file starts downloading at ${fmt(t.biggest.start, 0)} ms (MediaPipe's at ${fmt(mt.biggest?.start, 0)} ms)` : ''}; models ready ${fmt(t.ready - t.lastDownload, 0)} ms after the last download (MediaPipe ${fmt(mt.ready - mt.lastDownload, 0)} ms); first frame ${fmt(t.firstFrame - t.ready, 0)} ms (MediaPipe ${fmt(mt.firstFrame - mt.ready, 0)} ms). ${r1 > GOAL_COLD ? 'What would fix it:' : 'What would make it faster still:'}`);
      out.push('');
      if (ortBig) {
        const late = t.onnxEnd != null && t.biggest.start >= t.onnxEnd;
        out.push(`- **onnxruntime-web's WASM** (${MB(t.biggest.bytes)} for a ${MB(c.files.find((f) => f.path.endsWith('.onnx'))?.bytes)} model) ` +
          (late ? `starts downloading only at ${fmt(t.biggest.start, 0)} ms, after the AU model's bytes (in at ${fmt(t.onnxEnd, 0)} ms), when the first InferenceSession is created: fetch it in parallel with the model in \`createAuRegressor\` (hand the bytes over as \`ort.env.wasm.wasmBinary\`) and add \`<link rel="preload">\` hints for it and the models to the app's page. ` : `is the largest download and compile. `) +
          `Larger: onnxruntime-web's WASM carries every operator for a model that uses a dozen; its reduced-operator build (built from source with only the AU and detector models' operators) would cut most of the ${MB(t.biggest.bytes)} and of its start-up, which runs before the first frame (the AUs stay in onnxruntime-web, as the design fixes).`);
      }
      const k = cold.compile?.ours, km = cold.compile?.mediapipe;
      if (k) {
        out.push(`- **Compiling onnxruntime-web's code as it first runs** (one traced load of the production page, until the first frame; tracing slows a load, so these are shares, not the medians above): V8 compiled ${k.lazyCount} WASM functions lazily on the page's thread, ${fmt(k.lazyMs, 0)} ms (the largest alone ${fmt(k.largest?.ms, 0)} ms), and its optimising compiler spent ${fmt(k.topTierMs, 0)} ms of CPU on ${k.topTierThreads} background thread(s) recompiling the code that ran longest, on the same ${cpus().length} cores` +
          (km ? `; MediaPipe's page: ${km.lazyCount} functions, ${fmt(km.lazyMs, 0)} ms lazily, ${fmt(km.topTierMs, 0)} ms optimising` : '') +
          `. Our own core is ${MB(c.files.find((f) => /aumotion_core.*\.wasm$/.test(f.path))?.bytes)} of the WASM the page compiles, onnxruntime-web ${MB(c.files.find((f) => /ort-wasm.*\.wasm$/.test(f.path))?.bytes)}: the lazy compiles are mostly onnxruntime's initialisation and first session, code that runs once. A page cannot set V8's tiering (the CLI does), so less code to run is what shortens it: the shipped models are already saved optimised, so session creation skips onnxruntime's graph rewrites (models/tools/ort_optimize.py); what remains is onnxruntime's own initialisation, which only its reduced-operator build would shorten.`);
      }
      out.push('');
    }
  }
  return out;
}

const signed = (v) => (v == null ? 'n/a' : `${v < 0 ? '−' : '+'}${Math.abs(v).toFixed(1)}`);
function agreeCells(a) {
  return `${fmt(a.mae, 3)} / ${fmt(a.maeRaw, 3)} | ${fmt(a.r, 2)} / ${fmt(a.rRaw, 2)} (${a.activeAus}) | ${fmt(a.yaw, 1)} (${signed(a.yawBias)}) | ${fmt(a.pitch, 1)} (${signed(a.pitchBias)}) | ${fmt(a.roll, 1)} (${signed(a.rollBias)})`;
}

/** Start-up against the per-frame cost after it (from the start-up row), each side: where the CLI's time goes. */
function cliBottleneck(rows) {
  const up = rows.find((r) => r.startup), clips = rows.filter((r) => !r.startup && r.frames > 1);
  if (!up || !clips.length) return '';
  const perFrame = (k) => mean(clips.map((r) => (r[k] - up[k]) / (r.frames - 1)));
  const ours = perFrame('ours'), theirs = perFrame('mediapipe');
  const share = mean(clips.map((r) => up.ours / r.ours));
  const decodeShare = mean(clips.map((r) => r.decode / r.ours));
  return ` Start-up (the one-frame row) is ${fmt(up.ours, 0)} ms for ours and ${fmt(up.mediapipe, 0)} ms for MediaPipe; after it each frame adds ${fmt(ours)} ms for ours (decode and JSON included) and ${fmt(theirs)} ms for MediaPipe. ` +
    (Number.isFinite(decodeShare) ? `ffmpeg's decode alone (its own whole process) is ${Math.round(100 * decodeShare)}% of ours' time; in the CLI it runs beside the tracker, read into a ring of frames on its own thread (web/src/node/videoReaderWorker.js), so the tracker does not wait on the pipe. ` : '') +
    (up.ours > up.mediapipe && share > 0.5
      ? `On these clips start-up is ${Math.round(100 * share)}% of ours' time, the next bottleneck; per frame ours is already ${fmtRatio(ours / theirs)} MediaPipe's. Every start loads Node and the modules, compiles onnxruntime-web's 14 MB WASM, creates two sessions (the detector's refinement session only when a detection needs it) and loads the core and the SDM model (bin/aumotion.js raises V8's WASM tiering budget to 100 M, so that start-up code that runs once is not recompiled by the optimising compiler, a compile the process waited for at exit: one frame 1.09 → 0.72 s; \`--liftoff-only\` starts as fast but makes a 200-frame clip 20–35 % slower). Measured with \`node --cpu-prof\`: compiling the WASM takes ~60 ms (V8 compiles it lazily); onnxruntime-web's first InferenceSession, which initialises its runtime, ~0.3 s, nearly all of it onnxruntime's own code running in WASM (a second session: 10–30 ms). Both models ship saved already optimised by onnxruntime and open with graph optimisation off (models/tools/ort_optimize.py; in fresh Node processes on a 2-core machine both sessions were ready ~350 ms sooner, 1.2 → 0.85 s). Next: an onnxruntime-web build with only the operators our two models use (its reduced-operator build): the first frame needs the detector's session, so onnxruntime's initialisation stays on the critical path.`
      : `The per-frame cost is the larger part: ${fmtRatio(ours / theirs)} MediaPipe's.`);
}

function report({ rows, chromium, cold, cli, exported, startedAt, seconds, load0, load1 }) {
  const mp = (v) => (HAVE_MP ? v : NA_MP);
  const L = [];
  L.push('# Benchmarks', '');
  L.push(`Generated by \`npm run bench\` (tests/bench/bench.js) on ${startedAt.toISOString().slice(0, 10)}, in ${Math.round(seconds)} s. Do not edit by hand: rerun the command.`, '');
  L.push('## Setup', '', '| | |', '|---|---|');
  L.push(`| machine | ${cpus()[0]?.model ?? 'cpu'}, ${cpus().length} cores, ${Math.round(totalmem() / 2 ** 30)} GiB, Linux ${release()}; load average ${load0.map((v) => v.toFixed(2)).join(' ')} at start, ${load1.map((v) => v.toFixed(2)).join(' ')} at the end (the cores are shared: every number is a median) |`);
  L.push(`| browser | ${chromium ? `headless Chromium ${chromium.version} (playwright-core ${pkgVersion('playwright-core')}), flags \`${[...CHROMIUM_ARGS, ...MEMORY_ARGS].join(' ')}\`; pages cross-origin isolated (COOP/COEP) so onnxruntime-web can use threads` : 'n/a (no Chromium)'} |`);
  L.push(`| Node | ${process.version} |`);
  L.push(`| packages | onnxruntime-web ${pkgVersion('onnxruntime-web')}, @mediapipe/tasks-vision ${pkgVersion('@mediapipe/tasks-vision')}, three ${pkgVersion('three')}; for the CLI comparison, Python mediapipe ${pythonMediapipeVersion() ?? 'not installed'} |`);
  L.push(`| MediaPipe | ${HAVE_MP ? 'Face Landmarker, `../shared/data/teacher/face_landmarker.task`, `delegate: \'CPU\'`, `runningMode: \'VIDEO\'`, `numFaces: 1`, blendshapes and transformation matrix on, `detectForVideo(ImageData, t)`; its WASM (`node_modules/@mediapipe/tasks-vision/wasm`) is single-threaded only' : NA_MP} |`);
  L.push(`| frames | ${rows.map((r) => `${r.name} (${r.frames} frames, ${fmt(r.fps, 2)} fps)`).join('; ')}: ${rows[0]?.synthetic ? 'made once from a face-api demo photo (pan, zoom, roll)' : 'decoded once with ffmpeg'}, ${W}×${H} RGBA (clips letterboxed), served raw; both pipelines get the same \`ImageData\` |`);
  L.push('| command | `npm run bench` (smoke run: `npm run bench -- --quick`, writes nothing) |', '');
  if (chromium && HAVE_MP) {
    const ratios = (th) => rows.map((r) => r.timing[th].ours.median / r.timing[th].mediapipe.median);
    const span = (xs) => { const lo = fmtRatio(Math.min(...xs)), hi = fmtRatio(Math.max(...xs)); return lo === hi ? lo : `${lo}–${hi}`; };
    const ok = (xs, goal) => (Math.max(...xs) <= goal ? 'goal met' : Math.min(...xs) > goal ? 'goal missed' : 'goal missed on some');
    const pooled = agreement(rows.flatMap((r) => r.pairs));
    L.push('## Summary', '');
    L.push(`- Whole frame, ours/MediaPipe (goal ≤ ${GOAL_FRAME}×): ${span(ratios(1))} with 1 thread, ${span(ratios(2))} with 2 threads over ${rows.length} clip(s): ${ok([...ratios(1), ...ratios(2)], GOAL_FRAME)}.`);
    if (cold.ours1 && cold.mediapipe) L.push(`- Cold start, ours/MediaPipe (goal ≤ ${GOAL_COLD}×): ${fmtRatio(cold.ours1.coldMs / cold.mediapipe.coldMs)} with 1 thread (${fmt(cold.ours1.coldMs, 0)} vs ${fmt(cold.mediapipe.coldMs, 0)} ms), ${fmtRatio(cold.ours2.coldMs / cold.mediapipe.coldMs)} with 2 threads; download ${MB(cold.ours1.bytes)} vs ${MB(cold.mediapipe.bytes)}` +
      (cold.oursBuilt && cold.mediapipeBuilt ? `; both pages built by vite (as the app ships): ${fmtRatio(cold.oursBuilt.coldMs / cold.mediapipeBuilt.coldMs)} (${fmt(cold.oursBuilt.coldMs, 0)} vs ${fmt(cold.mediapipeBuilt.coldMs, 0)} ms).` : '.'));
    if (exported?.length) {
      const xs = exported.map((e) => e.warm.exportX);
      L.push(`- Page video export at 640×480 (goal ≥ ${GOAL_EXPORT_X}× real time): ${fmt(Math.min(...xs), 1)}×–${fmt(Math.max(...xs), 1)}× over ${xs.length} clip(s), the app as built, a second drop of each file: ${Math.min(...xs) >= GOAL_EXPORT_X ? 'goal met' : Math.max(...xs) < GOAL_EXPORT_X ? 'goal missed' : 'goal missed on some'} ([Page video export](#page-video-export-the-app-as-it-ships)).`);
    }
    if (pooled) L.push(`- Agreement with MediaPipe over ${pooled.frames} frames: AU MAE ${fmt(pooled.mae, 3)}, mean r ${fmt(pooled.r, 2)} over the ${pooled.activeAus} AUs that move; head yaw / pitch / roll MAE ${fmt(pooled.yaw, 1)}° / ${fmt(pooled.pitch, 1)}° / ${fmt(pooled.roll, 1)}°.`);
    L.push('- Where the time goes, and what would fix what misses: [Analysis](#analysis-generated-from-the-numbers-above).', '');
  }

  if (chromium) {
    L.push('## Whole frame: ours vs MediaPipe, same browser, same frames', '');
    L.push(`Ours = \`await aumotion.process(imageData, w, h, t)\` (detector when needed, SDM track, EPnP, crop, AU int8, 1€ filter); MediaPipe = \`detectForVideo(imageData, t)\`. Timed in alternating blocks of ${BLOCK} frames (ours ${BLOCK}, MediaPipe the same ${BLOCK}, ...) after a ${QUICK ? 4 : 20}-frame warm-up, ${PASSES} pass(es) over the clip; median and p90 over all timed frames; fps = 1000 / mean frame time. Goal: ratio ≤ ${GOAL_FRAME}×.`, '');
    L.push('| clip | frames | ours 1 thr median / p90 ms | fps | ours 2 thr median / p90 ms | fps | MediaPipe median / p90 ms | fps | ours/MediaPipe 1 thr | 2 thr |');
    L.push('|---|---|---|---|---|---|---|---|---|---|');
    for (const r of rows) {
      const a = r.timing[1], b = r.timing[2];
      const m = a.mediapipe, m2 = b.mediapipe;
      L.push(`| ${r.name} | ${a.n} | ${fmt(a.ours.median)} / ${fmt(a.ours.p90)} | ${fmt(fps(a.ours), 0)} | ${fmt(b.ours.median)} / ${fmt(b.ours.p90)} | ${fmt(fps(b.ours), 0)} | ` +
        `${m ? `${fmt(m.median)} / ${fmt(m.p90)}` : NA_MP} | ${m ? fmt(fps(m), 0) : ''} | ${m ? `${fmtRatio(a.ours.median / m.median)} (${fmtRatio(a.pairedRatio)})` : mp('n/a')} | ${m2 ? `${fmtRatio(b.ours.median / m2.median)} (${fmtRatio(b.pairedRatio)})` : mp('n/a')} |`);
    }
    L.push('', 'Ratio = ours median / MediaPipe median of the same page (each thread count has its own page, which times both); in brackets the paired ratio, the median over blocks of (our block median / the next MediaPipe block median), which cancels slow changes in machine load. MediaPipe ships no multi-threaded WASM, so its two columns are the same pipeline timed twice.', '');
    const workers = (th) => [...new Set(rows.map((r) => r.timing[th].workers))].join('/');
    L.push(`Web workers started by the pages (onnxruntime-web's thread pool): ${workers(1)} with 1 thread, ${workers(2)} with 2 threads; \`navigator.hardwareConcurrency\` = ${rows[0].timing[1].hardwareConcurrency}.`, '');

    L.push('## Cold start, download, memory', '');
    L.push(`A fresh browser context (empty caches) per load; cold start = navigation start to the first frame's result (the first frame is fetched in parallel, as a camera would start); median of ${COLD_REPS} loads each. ` +
      '"Production build" = the same page built by `vite build` (tests/bench/builtBenchPage.js), the way the app ships: each pipeline one chunk loaded by dynamic import, its WASM and models emitted beside it; the other rows load our source modules one import at a time, while MediaPipe\'s package is one bundled module either way. ' +
      'Bytes = what the pipeline fetched (the bench page, its module and the frames excluded), as served (uncompressed) and gzip -6 of the same files. ' +
      `Memory = peak over the first frame and ${COLD_FRAMES} more, minus an empty bench page holding the same frames: the JS heap's peak (\`performance.memory.usedJSHeapSize\`, unrounded, sampled after every frame, main thread) + the WebAssembly memories the page created (recorded by a hook on \`WebAssembly.Memory\`/\`instantiate\`; they never shrink, so their size is their peak). GPU memory (MediaPipe uploads each frame to a WebGL texture) and compiled code are not included.`, '');
    L.push('| pipeline | cold start ms | ready ms (models loaded) | ours/MediaPipe | downloaded | gzip | files | peak memory | WASM | JS heap | face on 1st frame |');
    L.push('|---|---|---|---|---|---|---|---|---|---|---|');
    const coldRow = (label, c, reference = cold.mediapipe) => {
      if (!c) return `| ${label} | ${NA_MP} | | | | | | | | | |`;
      const ratio = reference ? fmtRatio(c.coldMs / reference.coldMs) : NA_MP;
      return `| ${label} | ${fmt(c.coldMs, 0)} | ${fmt(c.readyMs, 0)} | ${label.startsWith('MediaPipe') ? '' : ratio} | ${MB(c.bytes)} | ${MB(c.gzip)} | ${c.files.length} | ${MB(c.memory)} | ${MB(c.wasm)} | ${MB(c.heapPeak)} | ${c.faces}/${c.reps} |`;
    };
    L.push(coldRow('ours, 1 thread', cold.ours1), coldRow('ours, 2 threads', cold.ours2), coldRow('MediaPipe Face Landmarker', cold.mediapipe),
      coldRow('ours, 1 thread, production build', cold.oursBuilt, cold.mediapipeBuilt), coldRow('MediaPipe Face Landmarker, production build', cold.mediapipeBuilt), '');
    for (const [label, c] of [['Ours (1 thread)', cold.ours1], ['MediaPipe', cold.mediapipe], ['Ours (1 thread), production build', cold.oursBuilt], ['MediaPipe, production build', cold.mediapipeBuilt]]) {
      if (c) L.push(`${label}, the median load: ${timelineText(c)}.`, '');
    }
    if (chromium.outside.length) L.push(`Requests to other hosts, aborted by the bench (nothing leaves the machine): ${chromium.outside.map((o) => `\`${o.request}\` (from: ${o.pages.join(', ')})`).join('; ')}. ${chromium.outside.some((o) => o.pages.includes('ours')) ? '' : 'Our cold pages made none.'}`, '');
    for (const [label, c] of [['ours', cold.ours1], ['MediaPipe', cold.mediapipe]]) {
      if (c) L.push(`${label} downloads: ${[...c.files].sort((a, b) => b.bytes - a.bytes).map((f) => `\`${f.path}\` ${MB(f.bytes)}`).join(', ')}.`, '');
    }

    L.push('## Ours stage by stage (Chromium)', '');
    L.push('Medians (p90) in ms over the clip\'s frames: each stage timed on its own in a second pass; "inside" = the stage times process() reports itself (`frame.ms`) during the whole-frame pass. "track" = a frame tracked from the previous one, EPnP included; "detect+fit" = a frame after `reset()` (face detector on the frame scaled to 320 px, then the fit); EPnP alone in batches of 100 calls; AU = int8 model (the shipped default). "CNN detect" = the CNN face detector alone (web/src/faceDetector.js, models/face_detector.onnx, 160x128 input, onnxruntime-web), the step the pipeline runs when no face is tracked, as re-acquisition in a video runs it (`deferRefine`: the refinement pass only when the fits from the unrefined starts fail); "CNN detect+acquire" = a frame after a loss on that path (track finds nothing, then pipeline.js `detectAndAcquire` with `deferRefine`: detect, fit from its boxes, the refinement if they fail, start tracking); "MediaPipe frame" = MediaPipe\'s whole `detectForVideo()` on the same clip, for scale.', '');
    L.push('| clip | CNN detect | CNN detect+acquire | MediaPipe frame | Haar detect+fit | track | EPnP alone | crop | AU 1 thr | AU 2 thr | rig update | sum track+crop+AU (1 thr) | whole frame 1 thr (inside: track / crop+AU+1€) | whole frame 2 thr (inside) |');
    L.push('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|');
    for (const r of rows) {
      const s = r.timing[1].stages, s2 = r.timing[2].stages;
      const rig = s.rig == null ? 'n/a (no avatarRig.js)' : s.rig.error ? `n/a (${s.rig.error})` : `${fmt(s.rig.median)} (${fmt(s.rig.p90)})`;
      const sum = (s.track.median ?? 0) + (s.crop.median ?? 0) + (s.au.median ?? 0);
      const c = (x) => `${fmt(x.median)} (${fmt(x.p90)})`;
      const inside = (t) => (t.inProcess ? ` (${fmt(t.inProcess.track.median)} / ${fmt(t.inProcess.au.median)})` : '');
      L.push(`| ${r.name} | ${s.cnnDetect?.n ? c(s.cnnDetect) : 'n/a'} | ${s.cnnAcquire?.n ? c(s.cnnAcquire) : 'n/a'} | ${fmt(r.timing[1].mediapipe?.median)} | ${c(s.detect)} | ${c(s.track)} | ${fmt(s.epnp.median)} | ${c(s.crop)} | ${c(s.au)} | ${c(s2.au)} | ${rig} | ${fmt(sum)} | ${fmt(r.timing[1].ours.median)}${inside(r.timing[1])} | ${fmt(r.timing[2].ours.median)}${inside(r.timing[2])} |`);
    }
    L.push('', `Rig update = \`rig.apply(aus, pose)\` (web/src/avatarRig.js, morph targets and head node, no render) on ${chromium.avatar ? chromium.avatar.label : 'no avatar (n/a)'}; it is not part of "whole frame" (MediaPipe has no rig).`, '');
    const loads = chromium.timing.map((t) => t[1]?.stages?.rig?.load?.median).filter((v) => v > 0);
    if (loads.length) L.push(`Avatar load (parse + bind from downloaded bytes, \`loadAvatar(bytes)\`, median of 5 per page): ${loads.map((v) => fmt(v, 1)).join(', ')} ms (goal ≤ 100 ms); rig update goal ≤ 0.2 ms.`, '');

    L.push('## Agreement with MediaPipe (same frames, frames where both found a face)', '');
    if (!HAVE_MP) L.push(NA_MP, '');
    else {
      L.push(`MediaPipe's 52 blendshapes mapped to our 24 AUs as in training (models/au/aus.py: same names, \`${[...ARKIT_SPLIT_AUS].join(' ')}\` = mean of Left and Right, clipped to 0..1); its head angles from the facial transformation matrix as in models/au/teacher.py (nearest rotation, R = Ry(yaw)·Rx(−pitch)·Rz(roll)). ` +
        `"ours" = the pipeline's output (1€-filtered), "raw" = the model's output before the filter. MAE over all 24 AUs; r = Pearson per AU, averaged over the AUs that move in MediaPipe on that clip (sd ≥ ${ACTIVE_SD}).`, '');
      L.push('| clip | frames | AU MAE ours / raw | mean r ours / raw (AUs) | yaw MAE ° (mean ours − MP) | pitch MAE ° (mean) | roll MAE ° (mean) |');
      L.push('|---|---|---|---|---|---|---|');
      for (const r of rows) {
        const a = r.agreement;
        L.push(a ? `| ${r.name} | ${a.frames} | ${agreeCells(a)} |` : `| ${r.name} | 0 | n/a | n/a | n/a | n/a | n/a |`);
      }
      const pooled = agreement(rows.flatMap((r) => r.pairs));
      if (pooled) {
        L.push(`| **all clips** | ${pooled.frames} | ${agreeCells(pooled)} |`, '');
        for (const [name, mae, b] of [['yaw', pooled.yaw, pooled.yawBias], ['pitch', pooled.pitch, pooled.pitchBias], ['roll', pooled.roll, pooled.rollBias]]) {
          if (mae > 2 && Math.abs(b) > 0.7 * mae) L.push(`${name[0].toUpperCase()}${name.slice(1)}: most of the ${fmt(mae, 1)}° MAE is a constant offset (mean ours − MediaPipe ${signed(b)}°): the two "frontal" poses differ (ours: the mean 300-W pose; see models/MODEL_CARD_sdm68.md and models/au/DATASET.md).`, '');
        }
        L.push('Per AU, all clips pooled:', '');
        L.push('| AU | MediaPipe mean (sd) | ours mean | MAE ours / raw | r ours / raw | moves in MediaPipe (sd ≥ ' + ACTIVE_SD + ') |', '|---|---|---|---|---|---|');
        AU_NAMES.forEach((n, k) => {
          const a = pooled.perAu[k];
          L.push(`| ${n} | ${fmt(a.mpMean, 3)} (${fmt(a.mpSd, 3)}) | ${fmt(a.oursMean, 3)} | ${fmt(a.mae, 3)} / ${fmt(a.maeRaw, 3)} | ${fmt(a.r, 2)} / ${fmt(a.rRaw, 2)} | ${a.mpSd >= ACTIVE_SD ? 'yes' : 'no'} |`);
        });
        L.push('');
      }
    }
  }

  L.push('## Node (WASM) and native, per frame', '');
  L.push('| clip | WASM track median / p90 ms | WASM detect+fit median ms | native process mean ms | WASM EPnP median ms | native EPnP ms | crop ms | AU int8 median / p90 ms | AU float32 median / p90 ms |');
  L.push('|---|---|---|---|---|---|---|---|---|');
  for (const r of rows) {
    const w = r.wasm;
    L.push(`| ${r.name} | ${fmt(w.track.median)} / ${fmt(w.track.p90)} | ${fmt(w.detectAndFit.median)} | ${fmt(r.native?.processMean)} | ${fmt(w.epnp.median)} | ${fmt(r.native?.epnpMs)} | ${fmt(w.crop.median)} | ${fmt(w.au.median)} / ${fmt(w.au.p90)} | ${fmt(w.auFloat.median)} / ${fmt(w.auFloat.p90)} |`);
  }
  L.push('', 'Node: onnxruntime-web wasm backend, 1 thread. Native "process" averages all frames, including the first detection.', '');
  if (rows.some((r) => r.throughput)) {
    L.push('## `aumotion track` throughput (Node, one job)', '');
    L.push('The whole pipeline per frame as one `aumotion track` job runs it (`web/src/node/throughput.js`, also `npx aumotion bench <video>`): 640×480 frames already decoded, 2 timed passes from a reset pipeline. × real time = processed frames/s ÷ the clip\'s frame rate. `--jobs N` runs N such jobs in parallel.', '');
    L.push('| clip | frames (with a face) | ms/frame mean / p50 / p95 | frames/s | × real time |', '|---|---|---|---|---|');
    for (const r of rows.filter((x) => x.throughput)) {
      const t = r.throughput;
      L.push(`| ${r.name} | ${t.frames} (${t.framesWithFace}) | ${fmt(t.msPerFrame.mean)} / ${fmt(t.msPerFrame.p50)} / ${fmt(t.msPerFrame.p95)} | ${fmt(t.fps, 0)} | ${fmt(t.realtime, 1)}× |`);
    }
    L.push('');
  }
  if (cli) {
    L.push('## `aumotion track` vs MediaPipe\'s native Python build (whole process)', '');
    if (cli.skipped) L.push(`Not measured: ${cli.skipped}.`, '');
    else {
      const { lines, ratio } = cliTable(cli.rows);
      L.push(`A user batch-processing clips (\`tests/bench/cli_vs_mediapipe.mjs\`): the whole process of \`aumotion track <clip> -o out.json --jobs 1\` (Node start, WASM and models, ffmpeg decode, every frame, the JSON) against \`tests/bench/mediapipe_video.py\` (Python start, mediapipe import, model load, OpenCV decode, Face Landmarker VIDEO mode with blendshapes) on the same clips, the full clips; alternating runs, median of ${cli.reps}.`, '', ...lines, '',
        `All clips: ours/MediaPipe ${ratio.toFixed(2)}× (goal ≤ 0.5×: ${ratio <= 0.5 ? 'met' : 'missed'}).${cliBottleneck(cli.rows)}`, '');
    }
  }
  L.push(...analysis(rows, cold, chromium));
  return L.join('\n');
}

// ---------------------------------------------------------------------------------------------

/** The smoke run's checks (and the full run's): every pipeline ran and found the face. */
function sanityCheck(chromium) {
  const problems = [];
  for (const [k, runs] of Object.entries(chromium.coldRuns)) for (const r of runs) if (!r.face) problems.push(`cold page ${k}: no face on the first frame`);
  chromium.timing.forEach((perThreads, k) => {
    for (const [th, t] of Object.entries(perThreads)) {
      if (!(t.ours.median > 0)) problems.push(`set ${k} ${th} thr: no whole-frame timing`);
      if (!t.oursOut.some((o) => o.face)) problems.push(`set ${k} ${th} thr: ours found no face`);
      if (!t.crossOriginIsolated) problems.push('the bench page is not cross-origin isolated');
      if (HAVE_MP && !t.mpOut?.some((o) => o.face)) problems.push(`set ${k} ${th} thr: MediaPipe found no face`);
    }
  });
  if (chromium.errors.length) problems.push(`page errors: ${chromium.errors.join(' | ')}`);
  if (problems.length) throw new Error(`bench: ${problems.join('; ')}`);
}

// How a page gets every frame of a video file: WebCodecs through mediabunny (what the page uses) vs a
// playing <video> with requestVideoFrameCallback, both running the whole pipeline on each frame they get.
async function benchVideoAccess(clips) {
  if (!HAVE_CHROMIUM || !HAVE_SHARED || QUICK) return null;
  const html = readFileSync(join(ROOT, 'tests', 'browser', 'video-decode-bench.html'), 'utf8').replace('__IMPORT_MAP__', JSON.stringify(IMPORT_MAP));
  const routes = { '/bench/video-decode.html': { body: Buffer.from(html), type: 'text/html' } };
  clips.forEach((c, k) => { routes[`/bench/clip${k}.mp4`] = readFileSync(join(SHARED, 'videos', c)); });
  const server = await serveRepo(routes);
  const browser = await launchChromium(['--autoplay-policy=no-user-gesture-required']);
  try {
    const page = await browser.newPage();
    await page.goto(server.url('/bench/video-decode.html'));
    await page.waitForFunction(() => window.benchReady === true);
    const out = [];
    for (let k = 0; k < clips.length; k++) out.push({ clip: clips[k], runs: await page.evaluate((u) => window.benchDecode(u), `/bench/clip${k}.mp4`) });
    return out;
  } finally {
    await browser.close();
    server.close();
  }
}

function videoAccessSection(access) {
  if (!access) return [];
  const L = ['## Video files in the page: WebCodecs vs requestVideoFrameCallback', ''];
  L.push('The whole pipeline on the page\'s thread, on every frame each way delivers (tests/browser/video-decode-bench.html). "webcodecs" = mediabunny demux + `VideoDecoder`, each frame handed to the core in the decoder\'s own 4:2:0 layout, which the core converts to RGBA (`processVideoFrame`: what the page uses, in its worker; web/src/faceTracker.js loadVideoFrame); "rvfc ×r" = a playing `<video>` at playbackRate r with `requestVideoFrameCallback`: frames that arrive while the pipeline is busy are lost.', '');
  L.push('| clip | way | frames processed / in the clip | kept | wall s | processed frames/s |', '|---|---|---|---|---|---|');
  for (const { clip, runs } of access) {
    for (const r of runs) L.push(`| ${clip} | ${r.way}${r.rate ? ` ×${r.rate}` : ''} | ${r.processed} / ${r.total} | ${fmt((100 * r.processed) / r.total, 0)} % | ${fmt(r.seconds, 2)} | ${fmt(r.fps, 0)} |`);
  }
  L.push('', 'WebCodecs keeps every frame and is not tied to playback speed; `requestVideoFrameCallback` is bound to real time at ×1 and drops frames whenever processing or playback outruns the other, so the page decodes with WebCodecs.', '');
  return L;
}

async function main() {
  const startedAt = new Date(), load0 = loadavg(), t0 = performance.now();
  const real = !QUICK && HAVE_SHARED && HAVE_FFMPEG;
  const sets = real
    ? CLIPS.map((c) => loadClip(join(SHARED, 'videos', c), { width: W, height: H, maxFrames: MAX_FRAMES }))
    : [{ name: QUICK ? 'synthetic' : 'synthetic (sample6.jpg, pan/zoom/roll)', frames: syntheticFrames(QUICK ? 12 : 120), fps: 30 }];
  const rows = [];
  for (const set of sets) {
    const wasm = await benchWasm(set.frames);
    const native = benchNative(set.frames);
    const throughput = QUICK ? null : await measureThroughput({ ...set, width: W, height: H }, { passes: 2 });
    rows.push({ name: set.name, frames: set.frames.length, fps: set.fps, synthetic: !real, wasm, native, throughput });
    console.log(`node ${set.name}: track ${fmt(wasm.track.median)} ms, AU ${fmt(wasm.au.median)} ms; native ${fmt(native?.processMean)} ms`);
  }
  const chromium = await benchChromium(sets);
  const cold = {};
  if (chromium) {
    sanityCheck(chromium);
    rows.forEach((r, k) => {
      r.timing = chromium.timing[k];
      r.pairs = pairs(r.timing[1]);
      r.agreement = agreement(r.pairs);
    });
    cold.ours1 = coldSummary(chromium.coldRuns.ours1, chromium.baseline);
    cold.ours2 = coldSummary(chromium.coldRuns.ours2, chromium.baseline);
    cold.mediapipe = coldSummary(chromium.coldRuns.mediapipe, chromium.baseline);
    cold.oursBuilt = coldSummary(chromium.coldRuns.oursBuilt, chromium.baseline);
    cold.mediapipeBuilt = coldSummary(chromium.coldRuns.mediapipeBuilt, chromium.baseline);
    cold.defaultWorkers = chromium.defaultRun.workers;
    cold.compile = chromium.compile;
    for (const [k, c] of Object.entries(cold.compile)) console.log(`compile ${k}: ${JSON.stringify(c)}`);
    if (chromium.errors.length) console.log('page errors:', chromium.errors.join(' | '));
    if (chromium.outside.length) console.log('blocked requests to other hosts:', chromium.outside.map((o) => `${o.request} (${o.pages.join(', ')})`).join(' | '));
    for (const [k, c] of Object.entries(cold)) if (c?.files) console.log(`downloads ${k}: ${c.files.map((f) => `${f.path} ${f.bytes}`).join(', ')}`);
    for (const [k, c] of Object.entries(cold)) if (c?.files) console.log(`cold ${k}: ${fmt(c.coldMs, 0)} ms, ${MB(c.bytes)}, memory ${MB(c.memory)} (WASM ${MB(c.wasm)}, JS heap peak ${MB(c.heapPeak)})`);
    if (process.env.BENCH_DEBUG) console.log(JSON.stringify({ baseline: chromium.baseline, cold: chromium.coldRuns }, (k, v) => (k === 'files' || k === 'download' ? undefined : v)));
    for (const r of rows) if (r.agreement) console.log(`agreement ${r.name}: AU MAE ${fmt(r.agreement.mae, 3)}, r ${fmt(r.agreement.r, 2)}, yaw/pitch/roll MAE ${fmt(r.agreement.yaw, 1)}/${fmt(r.agreement.pitch, 1)}/${fmt(r.agreement.roll, 1)}`);
  } else {
    console.log('no Chromium: browser benchmark skipped');
  }
  const access = await benchVideoAccess(real ? CLIPS.slice(0, 2) : []);
  for (const a of access ?? []) console.log(`video access ${a.clip}: ${a.runs.map((r) => `${r.way}${r.rate ? 'x' + r.rate : ''} ${r.processed}/${r.total} ${fmt(r.fps, 0)} fps`).join(', ')}`);
  const exported = real && HAVE_CHROMIUM ? await benchPageExport(CLIPS.map((c) => join(SHARED, 'videos', c))) : null;
  for (const e of exported ?? []) console.log(`page export ${e.clip}: video ${fmt(e.warm.videoX, 1)}x, .glb ${fmt(e.warm.glbMs, 0)} ms, export ${fmt(e.warm.exportX, 1)}x real time (first drop ${fmt(e.first.exportX, 1)}x)`);
  const cliMissing = real ? cliBenchMissing() : 'no shared clips';
  const cli = cliMissing ? { skipped: cliMissing } : { reps: 3, rows: measureCliVsMediapipe(CLIPS.map((c) => join(SHARED, 'videos', c)), { reps: 3 }) };
  if (cli.rows) console.log(`cli vs MediaPipe native: ${cliTable(cli.rows).ratio.toFixed(2)}x`);
  const pipelineMs = Object.fromEntries(rows.filter((r) => r.timing).map((r) => [r.name, r.timing[1].ours.median]));
  const md = report({ rows, chromium, cold, cli, exported, startedAt, seconds: (performance.now() - t0) / 1000, load0, load1: loadavg() }) + '\n' +
    [...pageExportSection(exported, pipelineMs), ...videoAccessSection(access), ...auResponseSection(loadEval(ROOT))].join('\n');
  if (QUICK) {
    if (process.env.BENCH_DEBUG) console.log(md);
    console.log(`quick run done in ${((performance.now() - t0) / 1000).toFixed(1)} s (no report written)`);
    return;
  }
  writeFileSync(join(ROOT, 'docs', 'BENCHMARKS.md'), md);
  console.log(`wrote docs/BENCHMARKS.md (${((performance.now() - t0) / 1000).toFixed(0)} s)`);
}

main().catch((err) => {
  console.error(err);
  process.exit(1);
});
