// The benchmark page's module (tests/bench/browser-bench.html), driven by tests/bench/bench.js.
//
// ?mode=cold&pipeline=ours|mediapipe&threads=N&w=&h=&frames=K : a fresh page load to the first
//   processed frame (cold start), then K frames more and the page's memory; sets window.benchResult.
// ?mode=baseline : the same page with the frames but no pipeline (memory baseline).
// (no mode) : window.runTiming(options) times ours (whole process() and each stage) and MediaPipe
//   Face Landmarker on the same ImageData frames, interleaved in blocks so both see the same load.
//
// Our pipeline and MediaPipe are loaded with dynamic import() so that a cold page downloads only
// what its own pipeline needs.
import { stats, timeStages } from './stages.js';
import { FIRST_FRAME_MARK } from './wasmCompileTrace.js';

const MP_WASM = '/node_modules/@mediapipe/tasks-vision/wasm';

/** The MediaPipe Face Landmarker options of the comparison (CPU delegate, blendshapes + matrix). */
export function mediapipeOptions(modelAssetPath) {
  return {
    baseOptions: { modelAssetPath, delegate: 'CPU' },
    runningMode: 'VIDEO',
    numFaces: 1,
    outputFaceBlendshapes: true,
    outputFacialTransformationMatrixes: true,
  };
}

async function createMediaPipe(model) {
  const { FilesetResolver, FaceLandmarker } = await import('@mediapipe/tasks-vision');
  const fileset = await FilesetResolver.forVisionTasks(MP_WASM);
  return FaceLandmarker.createFromOptions(fileset, mediapipeOptions(model));
}

async function createOurs(threads) {
  const { createAumotion } = await import('/web/src/pipeline.js');
  return createAumotion({ au: { threads } });
}

/** What the bench keeps of a MediaPipe result: blendshape scores (teacher order) and the matrix. */
function mediapipeFrame(r, names) {
  const cats = r.faceBlendshapes?.[0]?.categories;
  const m = r.facialTransformationMatrixes?.[0];
  if (!cats?.length || !m) return { face: false };
  if (!names.length) for (const c of cats) names.push(c.categoryName);
  return { face: true, scores: cats.map((c) => c.score), matrix: Array.from(m.data), rows: m.rows, columns: m.columns };
}

function oursFrame(f) {
  const ok = f.face && f.pose.ok;
  return { face: f.face, mode: f.mode, aus: f.aus ? Array.from(f.aus) : null, ypr: ok ? Array.from(f.pose.yawPitchRoll) : null, quaternion: ok ? Array.from(f.pose.quaternion) : null };
}

function imagesOf(bytes, w, h, count) {
  const size = w * h * 4, out = [];
  for (let i = 0; i < count && (i + 1) * size <= bytes.length; i++) out.push(new ImageData(bytes.subarray(i * size, (i + 1) * size), w, h));
  return out;
}

async function fetchBytes(url) {
  return new Uint8ClampedArray(await (await fetch(url)).arrayBuffer());
}

// Memory: the JS heap's peak (performance.memory.usedJSHeapSize, unrounded with
// --enable-precise-memory-info, sampled after every frame; main thread) plus the WebAssembly memories
// the page created (recorded by the hook in the HTML; they never shrink, so their size is their
// peak; ORT's worker threads share its memory). measureUserAgentSpecificMemory() is not used: it
// does not count WebAssembly memory and it stalls on pages with workers.
class HeapPeak {
  constructor() { this.peak = 0; this.sample(); }
  sample() { const v = performance.memory?.usedJSHeapSize ?? 0; if (v > this.peak) this.peak = v; }
}

function wasmMemory() {
  let bytes = 0;
  for (const m of window.__wasmMemories ?? []) bytes += m.buffer.byteLength;
  return { wasm: bytes, wasmMemories: window.__wasmMemories?.size ?? 0 };
}

async function coldPage(q) {
  const w = Number(q.get('w')), h = Number(q.get('h')), more = Number(q.get('frames') ?? 0), pipeline = q.get('pipeline');
  const marks = { module: performance.now() };
  const firstFrame = fetchBytes('/bench/frame0.rgba'); // the "camera", in parallel with loading
  const heap = new HeapPeak();
  let run, face;
  if (pipeline === 'ours') {
    const aumotion = await createOurs(q.has('threads') ? Number(q.get('threads')) : undefined); // absent: the default
    marks.ready = performance.now();
    const img = imagesOf(await firstFrame, w, h, 1)[0];
    face = (await aumotion.process(img, w, h, 0)).face;
    run = async (img, i) => { await aumotion.process(img, w, h, (i + 1) * 40); };
  } else if (pipeline === 'mediapipe') {
    const lm = await createMediaPipe(q.get('model'));
    marks.ready = performance.now();
    const img = imagesOf(await firstFrame, w, h, 1)[0];
    face = mediapipeFrame(lm.detectForVideo(img, 1), []).face;
    run = async (img, i) => { lm.detectForVideo(img, (i + 2) * 40); };
  }
  marks.firstFrame = performance.now();
  performance.mark(FIRST_FRAME_MARK); // the end of the bench's compile trace
  heap.sample();
  // K frames more (the same frames for every pipeline and for the baseline), then memory.
  const images = imagesOf(await fetchBytes('/bench/cold.rgba'), w, h, more);
  for (let i = 0; i < images.length; i++) {
    if (run) await run(images[i], i);
    heap.sample();
  }
  // When each download finished (the timeline of the cold start).
  const resources = performance.getEntriesByType('resource').map((e) => ({ path: new URL(e.name).pathname, start: e.startTime, end: e.responseEnd }));
  return { pipeline: pipeline ?? 'baseline', marks, resources, face, heapPeak: heap.peak, heapMethod: performance.memory ? 'performance.memory.usedJSHeapSize' : null, ...wasmMemory(), workers: window.__workers ?? null, crossOriginIsolated: globalThis.crossOriginIsolated };
}

/**
 * Times ours and MediaPipe on the same frames. Per frame: our whole `process()` (tracker + crop +
 * AU + 1€ filter) and MediaPipe's `detectForVideo()`, in alternating blocks of `block` frames;
 * then our stages one by one (track, crop, AU), detect+fit after a reset, EPnP alone and, when an
 * avatar is given, the rig update.
 */
window.runTiming = async ({ w, h, count, threads, fps, frames, model, warmup = 20, block = 10, passes = 1, detectFrames = 15, avatar = null }) => {
  const images = imagesOf(await fetchBytes(frames), w, h, count);
  const n = images.length, dt = 1000 / fps, step = Math.max(1, Math.round(dt));
  const aumotion = await createOurs(threads);
  const lm = model ? await createMediaPipe(model) : null;
  let mpTs = 1;
  // Warm-up (JIT, caches, WASM memory growth): not timed.
  for (let i = 0; i < Math.min(warmup, n); i++) {
    await aumotion.process(images[i], w, h, i * dt);
    if (lm) { lm.detectForVideo(images[i], mpTs); mpTs += step; }
  }
  const ours = [], mp = [], oursOut = [], mpOut = [], mpNames = [], blockRatios = [];
  const inTrack = [], inAu = []; // process()'s own per-stage times (frame.ms), where it reports them
  for (let pass = 0; pass < passes; pass++) {
    aumotion.reset(); // each pass is the clip from its start (MediaPipe's timestamps just go on)
    for (let s = 0; s < n; s += block) {
      const e = Math.min(n, s + block);
      for (let i = s; i < e; i++) {
        const t0 = performance.now();
        const f = await aumotion.process(images[i], w, h, i * dt);
        ours.push(performance.now() - t0);
        if (f.ms && f.face) { inTrack.push(f.ms.track); inAu.push(f.ms.au); }
        if (pass === 0) oursOut[i] = oursFrame(f);
      }
      if (!lm) continue;
      const ourBlock = ours.slice(ours.length - (e - s));
      for (let i = s; i < e; i++) {
        const t0 = performance.now();
        const r = lm.detectForVideo(images[i], mpTs);
        mp.push(performance.now() - t0);
        mpTs += step;
        if (pass === 0) mpOut[i] = mediapipeFrame(r, mpNames);
      }
      // The pair of blocks ran back to back, under about the same machine load.
      blockRatios.push(stats(ourBlock).median / stats(mp.slice(mp.length - (e - s))).median);
    }
  }
  // Our stages one at a time (raw AU output: no 1€ filter here).
  const { tracker, regressor } = aumotion;
  const track = [], crop = [], au = [], raw = [];
  for (let pass = 0; pass < passes; pass++) {
    tracker.reset();
    for (let i = 0; i < n; i++) {
      const t = await timeStages({ tracker, regressor, cropSize: regressor.size }, images[i], w, h, i);
      if (pass === 0) raw[i] = t ? Array.from(t.aus) : null;
      if (!t) continue;
      if (t.mode === 'tracked') track.push(t.track);
      crop.push(t.crop);
      au.push(t.au);
    }
  }
  // Detect + fit: the first frame of a sequence, or the frame after a loss.
  const detect = [];
  for (let i = 0; i < Math.min(detectFrames, n); i++) {
    tracker.reset();
    const t0 = performance.now();
    tracker.process(images[i], w, h, i);
    detect.push(performance.now() - t0);
  }
  // The CNN face detector alone (web/src/faceDetector.js) as re-acquisition in a video runs it
  // (deferRefine: the refinement only when the unrefined starts fail), and a frame after a loss on the CNN
  // path: track (nothing tracked) + the pipeline's detectAndAcquire (detect, acquire, the refinement if needed).
  const cnnDetect = [], cnnAcquire = [];
  const { detectAndAcquire } = await import('/web/src/pipeline.js');
  if (aumotion.detector) {
    for (let i = 0; i < 5; i++) { // warm both sessions (not timed)
      const d = await aumotion.detector.detect(images[i % n].data, w, h, { deferRefine: true });
      if (d[0]) await aumotion.detector.refineDetection(images[i % n].data, w, h, d[0]);
    }
    for (let i = 0; i < Math.min(detectFrames, n); i++) {
      const t0 = performance.now();
      await aumotion.detector.detect(images[i].data, w, h, { deferRefine: true });
      cnnDetect.push(performance.now() - t0);
      tracker.reset();
      const t1 = performance.now();
      if (!tracker.track(images[i], w, h, i).face) await detectAndAcquire(aumotion.detector, tracker, images[i].data, w, h, { timeMs: i, deferRefine: true });
      cnnAcquire.push(performance.now() - t1);
    }
  }
  // EPnP alone on a tracked frame's landmarks (batches of 100 calls: performance.now() ticks 5 us).
  const epnp = [];
  const withFace = oursOut.findIndex((o) => o.face);
  if (withFace >= 0) {
    const { loadCore } = await import('/web/src/core.js');
    const core = await loadCore();
    tracker.reset();
    for (let i = Math.max(0, withFace - 2); i <= withFace; i++) tracker.process(images[i], w, h, i);
    const pts = core._malloc(136 * 4), out = core._malloc(11 * 4);
    core.HEAPF32.set(tracker.frame.landmarks, pts >> 2);
    for (let s = 0; s < 40; s++) {
      const t0 = performance.now();
      for (let k = 0; k < 100; k++) core._au_solve_pose(pts, w, h, out);
      epnp.push((performance.now() - t0) / 100);
    }
    core._free(pts);
    core._free(out);
  }
  // Rig update: rig.apply(aus, pose) on the avatar, cycling through this clip's results.
  let rig = null;
  if (avatar) {
    try {
      const { loadAvatar } = await import('/web/src/avatarRig.js');
      // Load = parse + bind from bytes already downloaded (what a page pays after the fetch), median of 5.
      const bytes = new Uint8Array(await (await fetch(avatar)).arrayBuffer());
      const loads = [];
      let r = null;
      for (let k = 0; k < 5; k++) {
        r?.dispose();
        const t0 = performance.now();
        r = await loadAvatar(bytes);
        loads.push(performance.now() - t0);
      }
      const inputs = oursOut.filter((o) => o.aus).map((o) => [Float32Array.from(o.aus), { ok: !!o.quaternion, quaternion: Float32Array.from(o.quaternion ?? [0, 0, 0, 1]) }]);
      if (!inputs.length) inputs.push([new Float32Array(24), null]);
      const times = [];
      for (let s = 0; s < 60; s++) {
        const t0 = performance.now();
        for (let k = 0; k < 20; k++) { const [a, p] = inputs[(s * 20 + k) % inputs.length]; r.apply(a, p); }
        times.push((performance.now() - t0) / 20);
      }
      rig = { ...stats(times), bindings: r.bindings?.length ?? null, load: stats(loads), bytes: bytes.byteLength };
      r.dispose();
    } catch (err) {
      rig = { error: String(err?.message ?? err).split('\n')[0] };
    }
  }
  await aumotion.dispose();
  lm?.close();
  return {
    n, threads, workers: window.__workers ?? null, crossOriginIsolated: globalThis.crossOriginIsolated, hardwareConcurrency: navigator.hardwareConcurrency,
    ours: stats(ours), inProcess: inTrack.length ? { track: stats(inTrack), au: stats(inAu) } : null, mediapipe: lm ? stats(mp) : null, pairedRatio: lm ? stats(blockRatios).median : null, blocks: blockRatios.length,
    stages: { track: stats(track), crop: stats(crop), au: stats(au), detect: stats(detect), cnnDetect: stats(cnnDetect), cnnAcquire: stats(cnnAcquire), epnp: stats(epnp), rig },
    oursOut, raw, mpOut: lm ? mpOut : null, mpNames,
  };
};

const query = new URLSearchParams(location.search);
if (query.get('mode') === 'cold' || query.get('mode') === 'baseline') {
  coldPage(query).then((r) => { window.benchResult = r; }, (err) => { window.benchResult = { error: String(err?.stack ?? err) }; });
}
window.benchReady = true;
