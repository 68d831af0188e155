// The npm package as another app gets it: `npm pack`, the tarball installed into a scratch project
// outside the repository, then
//   (a) Node (ESM): import 'aumotion', track a real face, the subpath exports and the default avatar;
//   (b) TypeScript: a .ts file type-checks against the declarations (moduleResolution bundler, node16);
//   (c) a vite page with <aumotion-avatar camera mirror>, served without COOP/COEP (not cross-origin
//       isolated: the single-threaded fallback), in headless Chromium on a fake camera: `frame` events
//       with a face, the avatar rendered (tests/output/package-widget.png), nothing outside the origin;
//   (d) the same widget from a plain static folder (the installed node_modules + an import map, no
//       bundler; tests/output/package-widget-static.png).
// The camera clip is made here from a photo that ships with an npm package (no ../shared needed).
// Needs npm and registry access (or a warm npm cache) for the scratch install; (c) and (d) need
// Chromium and ffmpeg.
import { after, before, test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync, spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { PNG } from 'pngjs';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { ROOT, SKIP_FFMPEG, samplePhoto, warpFrame } from './helpers/fixtures.js';
import { SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';

const OUT = join(ROOT, 'tests', 'output');
const PKG = JSON.parse(readFileSync(join(ROOT, 'package.json'), 'utf8'));
const LOCK = JSON.parse(readFileSync(join(ROOT, 'package-lock.json'), 'utf8'));
const lockVersion = (name) => LOCK.packages[`node_modules/${name}`].version;
const W = 640, H = 480, FRAMES = 60;
const skipBrowser = SKIP_CHROMIUM || SKIP_FFMPEG;

let tmp, app, packed, clip;

function run(cmd, args, cwd, { timeout = 180_000, input } = {}) {
  const r = spawnSync(cmd, args, { cwd, encoding: 'utf8', timeout, input, maxBuffer: 64 * 1024 * 1024, env: { ...process.env, npm_config_update_notifier: 'false' } });
  assert.equal(r.status, 0, `${cmd} ${args.join(' ')} failed (${r.status ?? r.signal}):\n${r.stdout}\n${r.stderr}`);
  return r;
}

// A 640x480 clip around one face of a group photo: the camera pans, zooms and rolls a little.
async function makeClip() {
  const img = samplePhoto(6);
  const tracker = await createFaceTracker({ options: { detectorMaxInputSide: 960 } });
  const found = tracker.process(img.data, img.width, img.height, 0);
  assert.ok(found.face, 'a face in sample6.jpg');
  const [bx, by, bw, bh] = found.box, cx = bx + bw / 2, cy = by + bh / 2;
  const frames = [];
  for (let i = 0; i < FRAMES; i++) {
    const t = i / FRAMES;
    const s = (bw / 200) / (1 + 0.1 * Math.sin(2 * Math.PI * t)); // the face ~200 px wide
    const angle = 0.12 * Math.sin(2 * Math.PI * t);
    const a = s * Math.cos(angle), b = s * Math.sin(angle);
    const fx = W / 2 + 40 * Math.sin(2 * Math.PI * t), fy = H / 2;
    frames.push(warpFrame(img, { a, b, tx: cx - (a * fx - b * fy), ty: cy - (b * fx + a * fy) }, W, H));
  }
  tracker.dispose();
  return frames;
}

before(async () => {
  tmp = mkdtempSync(join(tmpdir(), 'aumotion-package-'));
  app = join(tmp, 'app');
  mkdirSync(app);
  // npm pack (prepack builds the TypeScript declarations into types/).
  const pack = run('npm', ['pack', '--json', '--pack-destination', tmp], ROOT);
  packed = JSON.parse(pack.stdout.slice(pack.stdout.search(/^\[/m)))[0];
  // The scratch project: ESM, the tarball plus the same vite and typescript as this repository.
  run('npm', ['init', '-y'], app);
  run('npm', ['pkg', 'set', 'type=module'], app);
  // three is a peer dependency: the app's own copy (as in an app that already uses three.js) is the one aumotion uses.
  run('npm', ['install', join(tmp, packed.filename), `three@${lockVersion('three')}`, `vite@${lockVersion('vite')}`, `typescript@${lockVersion('typescript')}`,
    '--prefer-offline', '--no-audit', '--no-fund', '--loglevel=error'], app, { timeout: 300_000 });
  clip = await makeClip();
  writeFileSync(join(tmp, 'frame0.rgba'), clip[0]);
}, { timeout: 420_000 });

after(() => { if (tmp) rmSync(tmp, { recursive: true, force: true }); });

test('the tarball is lean: runtime files, licences and model cards only', () => {
  const files = packed.files.map((f) => f.path);
  for (const need of ['package.json', 'README.md', 'CHANGELOG.md', 'LICENSE', 'web/src/index.js', 'web/src/element.js', 'web/src/worker/aumotionWorker.js',
    'types/web/src/index.d.ts', 'types/web/src/element.d.ts', 'wasm/dist/aumotion_core.js', 'wasm/dist/aumotion_core.wasm', 'models/sdm68.bin',
    'models/face_detector.bin', 'models/face_detector.onnx', 'models/au24.int8.onnx', 'models/MODEL_CARD_sdm68.md', 'models/MODEL_CARD_au24.md',
    'models/MODEL_CARD_detector.md', 'models/third_party/README.md',
    'public/avatars/aumotion-head.glb', 'public/avatars/LICENSE.md', 'bin/aumotion.js']) {
    assert.ok(files.includes(need), `${need} is in the tarball`);
  }
  const unwanted = files.filter((f) => /^(tests|docs|\.ci|\.cache|wasm\/src|build|models\/(au|tools|avatar)\/)|\.py$|^web\/(index\.html|src\/app\/)|\.test\.js$/.test(f));
  assert.deepEqual(unwanted, [], 'no tests, training scripts, sources of the build or the demo page');
  // Every export target exists in the tarball.
  for (const [key, target] of Object.entries(PKG.exports)) {
    for (const path of typeof target === 'string' ? [target] : Object.values(target)) assert.ok(files.includes(path.slice(2)), `exports["${key}"] -> ${path}`);
  }
  assert.ok(packed.size < 4 * 1024 * 1024, `the tarball is ${(packed.size / 1024 / 1024).toFixed(2)} MB`);
  assert.match(packed.version, /^\d+\.\d+\.\d+$/);
});

test('one three.js in the app: a peer dependency, installed once beside aumotion, at or above the lowest version tested', () => {
  assert.equal(PKG.dependencies.three, undefined, 'three is not a dependency of ours');
  assert.equal(PKG.peerDependencies.three, `>=${lockVersion('three')}`, 'the peer range starts at the version this repository tests with');
  assert.ok(existsSync(join(app, 'node_modules', 'three', 'package.json')), 'the app has three');
  assert.ok(!existsSync(join(app, 'node_modules', 'aumotion', 'node_modules', 'three')), 'no second copy nested under aumotion');
  const ls = JSON.parse(run('npm', ['ls', 'three', '--all', '--json'], app).stdout);
  const versions = new Set();
  (function walk(deps) { for (const [name, d] of Object.entries(deps ?? {})) { if (name === 'three') versions.add(d.version); walk(d.dependencies); } })(ls.dependencies);
  assert.deepEqual([...versions], [lockVersion('three')], 'one version of three in the whole tree');
});

test('Node (ESM, no DOM): import "aumotion", track a real face; subpath exports and the default avatar resolve', () => {
  writeFileSync(join(app, 'node-check.mjs'), `
    import { readFileSync, existsSync } from 'node:fs';
    import { fileURLToPath } from 'node:url';
    import { createAumotion, toTrackFrame, AU_NAMES, AumotionError, ERROR_CODES } from 'aumotion';
    import { AvatarRig } from 'aumotion/rig';
    import { inspectAvatar } from 'aumotion/exporter';
    import { createAumotionWorker } from 'aumotion/worker';
    const aumotion = await createAumotion();
    const f = await aumotion.process(new Uint8Array(readFileSync(process.argv[2])), ${W}, ${H}, 0);
    const json = toTrackFrame(f);
    const root = await import('aumotion');
    const internals = ['pipelineFrameToJSON', 'frameToJSON', 'trackFrameJSON', 'OneEuroFilter', 'TrackRecording', 'MediaError', 'AvatarError'].filter((n) => n in root);
    const avatar = await inspectAvatar();
    const glb = fileURLToPath(import.meta.resolve('aumotion/avatars/aumotion-head.glb'));
    const version = JSON.parse(readFileSync(fileURLToPath(import.meta.resolve('aumotion/package.json')), 'utf8')).version;
    console.log(JSON.stringify({ keys: Object.keys(json), frameKeys: Object.keys(f), internals, errorType: typeof AumotionError, codes: Object.keys(ERROR_CODES).length, face: f.face, index: f.index, aus: f.aus && Array.from(f.aus), landmarks: f.landmarks.length,
      ypr: Array.from(f.pose.yawPitchRoll), names: AU_NAMES.length, rig: typeof AvatarRig, worker: typeof createAumotionWorker,
      avatarMeshes: avatar.meshes.length, glb: existsSync(glb), version, document: typeof document }));
    await aumotion.dispose();
  `);
  const r = run('node', ['node-check.mjs', join(tmp, 'frame0.rgba')], app, { timeout: 60_000 });
  const out = JSON.parse(r.stdout.trim().split('\n').pop());
  assert.equal(out.document, 'undefined', 'no DOM in Node');
  assert.deepEqual(out.keys, ['index', 'time', 'face', 'confidence', 'box', 'landmarks', 'pose', 'aus']);
  assert.deepEqual(out.frameKeys, ['index', 'time', 'face', 'mode', 'confidence', 'box', 'landmarks', 'pose', 'aus', 'ms', 'width', 'height'], 'the one frame shape');
  assert.deepEqual(out.internals, [], 'internals are not on the root export');
  assert.equal(out.errorType, 'function');
  assert.ok(out.codes > 20, 'the documented error codes');
  assert.equal(out.face, true, 'the face in the photo is found');
  assert.equal(out.index, 0);
  assert.equal(out.aus.length, 24);
  assert.ok(out.aus.every((v) => v >= 0 && v <= 1), `AUs in 0..1: ${out.aus}`);
  assert.equal(out.landmarks, 136);
  assert.ok(out.ypr.every((v) => Math.abs(v) < 60), `yaw/pitch/roll ${out.ypr}`);
  assert.equal(out.names, 24);
  assert.equal(out.rig, 'function');
  assert.equal(out.worker, 'function');
  assert.ok(out.avatarMeshes > 0, 'the default avatar is read from the installed package');
  assert.ok(out.glb, 'aumotion/avatars/aumotion-head.glb resolves to a file');
  assert.equal(out.version, PKG.version);
});

test('TypeScript: the declarations resolve and type a frame (moduleResolution bundler and node16)', () => {
  writeFileSync(join(app, 'check.ts'), `
    import { createAumotion, loadAvatar, AU_NAMES, createAumotionWorker, type AumotionFrame, type AumotionFrameDetail, type ErrorCode, AumotionError } from 'aumotion';
    import { AumotionAvatarElement } from 'aumotion/element';
    import { AvatarRig } from 'aumotion/rig';
    import { exportAnimationGlb } from 'aumotion/exporter';

    const aumotion = await createAumotion({ smoothing: { minCutoff: 0.5, beta: 2 }, tracker: { options: { detectorMaxInputSide: 640 } } });
    const frame: AumotionFrame = await aumotion.process(new Uint8Array(640 * 480 * 4), 640, 480, 0);
    const index: number = frame.index;
    const time: number = frame.time;
    const face: boolean = frame.face;
    const box: Float32Array = frame.box;
    const landmarks: Float32Array = frame.landmarks;
    const aus: Float32Array | null = frame.aus;
    const yaw: number = frame.pose.yawPitchRoll[0];
    const firstAu: string = AU_NAMES[0];
    // @ts-expect-error face is a boolean (this line fails if the frame were typed any)
    const wrong: string = frame.face;
    // @ts-expect-error the filter's parameters are numbers
    await createAumotion({ smoothing: { minCutoff: 'fast' } });

    const rig = await loadAvatar('/avatar.glb', { mirror: true }); // an AvatarRig, or a VrmRig for a .vrm
    rig.apply(frame.aus, frame.pose);
    const supported: string[] = rig.supported;
    const gltfRig: boolean = rig instanceof AvatarRig;
    const el = document.querySelector('aumotion-avatar') as AumotionAvatarElement;
    el.addEventListener('frame', (e) => {
      const detail = (e as CustomEvent<AumotionFrameDetail>).detail;
      const first: number | undefined = detail.aus?.[0];
      const points: Float32Array = detail.landmarks;
      const ms: number = detail.time;
      const source: 'camera' | 'video' = detail.source;
      console.log(first, points, ms, source);
    });
    const blob: Promise<Blob> = el.exportGlb();
    const worker = await createAumotionWorker({ worker: false });
    const inWorker: boolean = worker.info.inWorker;
    const glb: Uint8Array = await exportAnimationGlb({ frames: [] });
    const code: ErrorCode = 'NO_FACE';
    // @ts-expect-error not one of the documented codes
    const badCode: ErrorCode = 'OOPS';
    const err = new AumotionError(code, 'no face');
    console.log(err.code, badCode, supported, gltfRig);
    console.log(index, time, face, box, landmarks, aus, yaw, firstAu, wrong, blob, inWorker, glb);
  `);
  const base = { target: 'es2022', lib: ['es2022', 'dom', 'dom.iterable'], strict: true, noEmit: true, skipLibCheck: true, types: [] };
  for (const [module, moduleResolution] of [['esnext', 'bundler'], ['node16', 'node16']]) {
    writeFileSync(join(app, `tsconfig.${moduleResolution}.json`), JSON.stringify({ compilerOptions: { ...base, module, moduleResolution }, files: ['check.ts'] }));
    run(join(app, 'node_modules', '.bin', 'tsc'), ['-p', `tsconfig.${moduleResolution}.json`], app, { timeout: 120_000 });
  }
});

// ---- the widget in headless Chromium ---------------------------------------------------------

const RECORDER = `
  window.__frames = []; window.__errors = [];
  // Listened for on the document: the events bubble out of the element.
  document.addEventListener('frame', (e) => window.__frames.push({ tag: e.target.localName, index: e.detail.index, time: e.detail.time, face: e.detail.face,
    aus: e.detail.aus?.length ?? 0, landmarks: e.detail.landmarks?.length ?? 0, ypr: e.detail.pose?.yawPitchRoll?.length ?? 0 }));
  document.addEventListener('error', (e) => { if (e.detail) window.__errors.push(e.detail); });
  document.addEventListener('avatarload', (e) => { window.__avatar = e.detail; });
`;

function cameraClip() {
  const y4m = join(tmp, 'camera.y4m');
  run('ffmpeg', ['-v', 'error', '-y', '-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', `${W}x${H}`, '-r', '25', '-i', '-', '-pix_fmt', 'yuv420p', y4m], tmp, { input: Buffer.concat(clip) });
  return y4m;
}

/** Opens `path` on a server over `root` (no COOP/COEP) with a fake camera; checks the widget. */
async function checkWidget(root, path, screenshot, size) {
  const y4m = existsSync(join(tmp, 'camera.y4m')) ? join(tmp, 'camera.y4m') : cameraClip();
  const server = await serveRepo({}, { root, isolated: false });
  const browser = await launchChromium(['--use-fake-device-for-media-stream', '--use-fake-ui-for-media-stream', `--use-file-for-fake-video-capture=${y4m}`]);
  const origin = new URL(server.url('/')).origin;
  const foreign = [], pageErrors = [];
  try {
    const context = await browser.newContext({ viewport: { width: 800, height: 600 } });
    await context.grantPermissions(['camera'], { origin });
    const page = await context.newPage();
    page.on('request', (r) => { if (!r.url().startsWith(origin) && !/^(data|blob):/.test(r.url())) foreign.push(r.url()); });
    page.on('pageerror', (e) => pageErrors.push(e.message));
    await page.goto(server.url(path));
    await page.waitForFunction(() => window.__frames.filter((f) => f.face).length >= 10 || window.__errors.length > 0, null, { timeout: 90_000 });
    const state = await page.evaluate(() => {
      const el = document.querySelector('aumotion-avatar');
      const r = el.getBoundingClientRect();
      return { frames: window.__frames, errors: window.__errors, avatar: window.__avatar, isolated: crossOriginIsolated, info: el.pipeline?.info,
        size: [r.width, r.height], hasRig: Boolean(el.rig), influences: el.rig ? el.rig.meshes.flatMap((m) => Array.from(m.morphTargetInfluences)) : [] };
    });
    assert.deepEqual(state.errors, [], 'no error events');
    mkdirSync(OUT, { recursive: true });
    const png = PNG.sync.read(await page.locator('aumotion-avatar').screenshot({ path: join(OUT, screenshot) }));
    await context.close();

    assert.equal(state.isolated, false, 'the page is not cross-origin isolated');
    assert.equal(state.info.crossOriginIsolated, false);
    assert.equal(state.info.auThreads, 1, 'onnxruntime-web runs single-threaded');
    const withFace = state.frames.filter((f) => f.face);
    assert.ok(withFace.length >= 10, `${withFace.length} frames with a face`);
    assert.ok(state.frames.every((f) => f.tag === 'aumotion-avatar'), 'frame events come from the element');
    assert.ok(withFace.every((f) => f.aus === 24 && f.landmarks === 136 && f.ypr === 3), 'frame details are AumotionFrames (68 interleaved landmarks, pose always there)');
    assert.ok(state.frames.every((f, i) => i === 0 || (f.index > state.frames[i - 1].index && f.time >= state.frames[i - 1].time)), 'indices and times increase');
    assert.equal(state.avatar?.missing.length, 0, 'the default avatar loaded with all 24 AUs');
    assert.ok(state.hasRig && state.influences.some((v) => v > 0.01), 'the face drives the avatar\'s morph targets');
    assert.deepEqual(state.size, size, 'element size');
    // The avatar is drawn: a good part of the element differs from its background (#1d2026 by default).
    let drawn = 0;
    const bgAt = (8 * png.width + 8) * 4; // near the top-left corner, inside the rounded border: background
    const [br, bg, bb] = [png.data[bgAt], png.data[bgAt + 1], png.data[bgAt + 2]];
    for (let i = 0; i < png.data.length; i += 4) if (Math.abs(png.data[i] - br) + Math.abs(png.data[i + 1] - bg) + Math.abs(png.data[i + 2] - bb) > 60) drawn++;
    assert.ok(drawn > 0.15 * png.width * png.height, `the avatar covers ${(100 * drawn / (png.width * png.height)).toFixed(1)} % of the element`);
    return state;
  } finally {
    await browser.close();
    server.close();
    assert.deepEqual(foreign, [], 'the page asked for nothing outside its origin');
    assert.deepEqual(pageErrors, [], 'no uncaught errors in the page');
  }
}

test('vite: a page with <aumotion-avatar camera mirror> builds and emits frame events (not cross-origin isolated)', { skip: skipBrowser, timeout: 240_000 }, async () => {
  writeFileSync(join(app, 'index.html'), `<!doctype html>
<html><head><meta charset="utf-8"><link rel="icon" href="data:,"><title>aumotion widget (vite)</title></head>
<body>
<aumotion-avatar camera mirror></aumotion-avatar>
<script type="module">
import 'aumotion/element';
${RECORDER}
</script>
</body></html>
`);
  const r = run(join(app, 'node_modules', '.bin', 'vite'), ['build', '--logLevel', 'warn'], app, { timeout: 120_000 });
  assert.doesNotMatch(r.stdout + r.stderr, /doesn't exist at build time/, 'every asset URL of the package resolves at build time');
  const assets = readdirSync(join(app, 'dist', 'assets'));
  for (const name of ['aumotion_core', 'sdm68', 'face_detector', 'au24.int8', 'aumotion-head', 'ort-wasm-simd-threaded', 'aumotionWorker']) {
    assert.ok(assets.some((a) => a.startsWith(name)), `${name} is in the build (${assets.join(', ')})`);
  }
  const state = await checkWidget(join(app, 'dist'), '/', 'package-widget.png', [360, 360]);
  assert.equal(state.info.inWorker, true, 'the pipeline runs in a module worker');
});

test('static folder: the installed package served as-is with an import map (no bundler)', { skip: skipBrowser, timeout: 240_000 }, async () => {
  const nm = '/node_modules';
  const imports = {
    aumotion: `${nm}/aumotion/web/src/index.js`,
    'aumotion/element': `${nm}/aumotion/web/src/element.js`,
    three: `${nm}/three/build/three.module.js`,
    'three/examples/jsm/': `${nm}/three/examples/jsm/`,
    'onnxruntime-web/wasm': `${nm}/onnxruntime-web/dist/ort.wasm.bundle.min.mjs`,
    mediabunny: `${nm}/mediabunny/dist/bundles/mediabunny.min.mjs`,
    '@gltf-transform/core': `${nm}/@gltf-transform/core/dist/index.js`,
    '@gltf-transform/extensions': `${nm}/@gltf-transform/extensions/dist/index.js`,
    'property-graph': `${nm}/property-graph/dist/index.mjs`,
    'ktx-parse': `${nm}/ktx-parse/dist/ktx-parse.modern.js`,
    'meshoptimizer/decoder': `${nm}/meshoptimizer/meshopt_decoder.mjs`,
    'meshoptimizer/encoder': `${nm}/meshoptimizer/meshopt_encoder.js`,
    '@pixiv/three-vrm': `${nm}/@pixiv/three-vrm/lib/three-vrm.module.js`, // loaded only for a .vrm avatar
  };
  for (const [name, path] of Object.entries(imports)) if (!name.endsWith('/')) assert.ok(existsSync(join(app, path)), `import map: ${name} -> ${path} exists`);
  writeFileSync(join(app, 'static.html'), `<!doctype html>
<html><head><meta charset="utf-8"><link rel="icon" href="data:,"><title>aumotion widget (static)</title>
<script type="importmap">${JSON.stringify({ imports }, null, 2)}</script>
<style>aumotion-avatar { width: 320px; height: 240px; --aumotion-background: #20304a; }</style>
</head>
<body>
<aumotion-avatar camera mirror worker="off"></aumotion-avatar>
<script type="module">
import 'aumotion/element';
${RECORDER}
</script>
</body></html>
`);
  const state = await checkWidget(app, '/static.html', 'package-widget-static.png', [320, 240]);
  assert.equal(state.info.inWorker, false, 'worker="off": the pipeline runs on the page');
});
