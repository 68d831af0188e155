// The media a user drops on the page, in headless Chromium: the production build (vite build,
// once) served with a strict Content-Security-Policy header (no eval; 'wasm-unsafe-eval' only;
// workers from 'self' only; the page's own meta CSP applies on top). One browser session for all
// of it (the tests share the page, its worker and the request log):
//   - Bad videos (zero bytes, text named .mp4, an MP4 cut before its index, one cut in its frames,
//     one cut late, audio only, MPEG-4 Part 2 and ProRes (codecs WebCodecs here cannot decode), no
//     face, 1x1) and bad avatars (not glTF, no morph targets, truncated, 65 MiB) each show a
//     specific message in #error; afterwards a good video still processes, the default avatar is
//     still shown, a good avatar loads; a 4K clip processes and its face is found.
//   - The live (fake) camera runs under the CSP: the worker, the WASM core and onnxruntime-web.
//   - A 10-minute video (6,000 frames at 320x240, 10 fps) processes with memory bounded: the page's
//     and the worker's JS heaps and the renderer processes' RSS, sampled every few seconds.
//   - Every request stays on the page's origin and is a GET (nothing is uploaded: camera frames and
//     videos never leave the page), no CSP violation, no uncaught error.
// (Good media end to end, live takes and downloads: page-e2e.test.js; no camera, no WebGL:
// page-environment.test.js.)
import { after, before, describe, test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync, readdirSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { writeTestAvatars } from './helpers/gltf.js';
import { ROOT, SKIP_FFMPEG, cutFile, faceFrames, ffmpeg, samplePhoto } from './helpers/fixtures.js';
import { SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';

const CSP = "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; worker-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; media-src 'self' blob: mediastream:; connect-src 'self' data: blob:; object-src 'none'; base-uri 'none'";
const skip = SKIP_CHROMIUM || SKIP_FFMPEG;
const MiB = 2 ** 20;
const mb = (n) => (n / MiB).toFixed(1);

const raw = (w, h, fps = 10) => ['-f', 'rawvideo', '-pix_fmt', 'rgba', '-s', `${w}x${h}`, '-r', String(fps), '-i', 'pipe:0'];


/** The media and avatar files of the tests, in `dir`. */
async function makeFiles(dir) {
  const p = (name) => join(dir, name);
  const cut = (from, to, fraction) => cutFile(p(from), p(to), fraction);
  const face = Buffer.concat(faceFrames(10));
  ffmpeg([...raw(640, 480), '-pix_fmt', 'yuv420p', p('face.mp4')], face);
  ffmpeg([...raw(640, 480), '-pix_fmt', 'yuv420p', '-movflags', '+faststart', p('face-faststart.mp4')], face);
  ffmpeg([...raw(640, 480), '-pix_fmt', 'yuv420p', '-movflags', '+faststart', p('long.mp4')], Buffer.concat(faceFrames(40)));
  ffmpeg([...raw(640, 480), '-pix_fmt', 'yuv420p', p('camera.y4m')], face);
  writeFileSync(p('empty.mp4'), '');
  writeFileSync(p('text.mp4'), 'a text file with a video\'s name\n');
  cut('face.mp4', 'cut-index.mp4', 0.3); // the moov atom (at the end) is cut off
  cut('face-faststart.mp4', 'cut-data.mp4', 0.3); // moov first: the frames are cut off
  cut('long.mp4', 'cut-late.mp4', 0.85); // the first frames survive
  ffmpeg(['-f', 'lavfi', '-i', 'sine=frequency=440:duration=1', p('audio.mp4')]);
  ffmpeg(['-i', p('face.mp4'), '-c:v', 'mpeg4', '-q:v', '3', p('mpeg4.mp4')]);
  ffmpeg(['-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=10:duration=1', '-c:v', 'prores_ks', p('prores.mov')]);
  ffmpeg(['-f', 'lavfi', '-i', 'testsrc=size=320x240:rate=10:duration=1', '-pix_fmt', 'yuv420p', p('noface.mp4')]);
  ffmpeg([...raw(1, 1), '-c:v', 'libvpx-vp9', '-pix_fmt', 'yuv420p', p('one-pixel.webm')], Buffer.alloc(12, 100));
  ffmpeg(['-loop', '1', '-framerate', '10', '-i', samplePhoto(6).path, '-t', '0.3', '-vf', 'scale=3840:-2,crop=3840:2160:0:0', '-pix_fmt', 'yuv420p', p('4k.mp4')]);
  writeFileSync(p('not-a-glb.glb'), 'this is not a 3D model');
  await writeTestAvatars(dir, 65 * MiB); // huge.glb: over the rig's 64 MiB default
  return p;
}

/** The 10-minute clip: 20 s of a slow pan over sample6's face (320x240, 10 fps, H.264) concatenated 30 times. */
function tenMinuteClip(dir) {
  const small = join(dir, 'small.png'), seg = join(dir, 'seg.mp4'), list = join(dir, 'list.txt'), out = join(dir, 'ten-minutes.mp4');
  ffmpeg(['-i', samplePhoto(6).path, '-vf', 'scale=864:-2', small]);
  ffmpeg(['-loop', '1', '-framerate', '10', '-i', small, '-t', '20', '-vf', 'crop=320:240:520+20*sin(2*PI*t/20):80+12*sin(4*PI*t/20)',
    '-c:v', 'libx264', '-preset', 'veryfast', '-g', '50', '-pix_fmt', 'yuv420p', seg]);
  writeFileSync(list, Array(30).fill(`file '${seg}'`).join('\n'));
  ffmpeg(['-f', 'concat', '-safe', '0', '-i', list, '-c', 'copy', out]);
  return out;
}

/** RSS of the renderer processes of the Chromium whose command line holds `tag`. */
function rendererRss(tag) {
  const procs = [];
  for (const pid of readdirSync('/proc').filter((d) => /^\d+$/.test(d))) {
    try {
      const stat = readFileSync(`/proc/${pid}/stat`, 'utf8');
      procs.push({ pid: +pid, ppid: Number(stat.slice(stat.lastIndexOf(')') + 2).split(' ')[1]), cmd: readFileSync(`/proc/${pid}/cmdline`, 'utf8'), status: readFileSync(`/proc/${pid}/status`, 'utf8') });
    } catch { /* gone */ }
  }
  const root = procs.find((x) => x.cmd.includes(tag) && !x.cmd.includes('--type='));
  if (!root) return null;
  const mine = new Set([root.pid]);
  for (let grew = true; grew;) {
    grew = false;
    for (const x of procs) if (!mine.has(x.pid) && mine.has(x.ppid)) { mine.add(x.pid); grew = true; }
  }
  return procs.filter((x) => mine.has(x.pid) && x.cmd.includes('--type=renderer'))
    .reduce((sum, x) => sum + Number(/VmRSS:\s+(\d+)/.exec(x.status)?.[1] ?? 0) * 1024, 0);
}

describe('the page under a strict CSP: bad media, a long video, nothing uploaded (headless Chromium)', { skip, timeout: 600_000 }, () => {
  let tmp, p, site, server, browser, page, origin, tag;
  const requests = [], foreign = [], nonGet = [], violations = [], consoleErrors = [], pageErrors = [], sockets = [];

  before(async () => {
    tmp = mkdtempSync(join(tmpdir(), 'aumotion-page-media-'));
    site = join(tmp, 'site');
    const { build } = await import('vite');
    await build({ configFile: join(ROOT, 'web', 'vite.config.js'), logLevel: 'error', build: { outDir: site, emptyOutDir: true } });
    p = await makeFiles(tmp);
    server = await serveRepo({}, { root: site, headers: { 'Content-Security-Policy': CSP } });
    origin = new URL(server.url('/')).origin;
    tag = p('camera.y4m'); // unique to this run: finds this browser's processes
    browser = await launchChromium(['--use-fake-device-for-media-stream', '--use-fake-ui-for-media-stream', `--use-file-for-fake-video-capture=${tag}`,
      '--enable-precise-memory-info', '--enable-blink-features=ForceEagerMeasureMemory', '--js-flags=--expose-gc']);
    const context = await browser.newContext({ viewport: { width: 1280, height: 1000 } });
    await context.grantPermissions(['camera'], { origin });
    page = await context.newPage();
    page.on('request', (r) => {
      requests.push(r.url());
      if (!r.url().startsWith(origin + '/') && !/^(data|blob):/.test(r.url())) foreign.push(r.url());
      if (r.method() !== 'GET' || r.postData()) nonGet.push(`${r.method()} ${r.url()}`);
    });
    page.on('websocket', (ws) => sockets.push(ws.url()));
    page.on('pageerror', (e) => pageErrors.push(e.message));
    const onConsole = (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); };
    page.on('console', onConsole);
    page.on('worker', (w) => w.on?.('console', onConsole));
    await page.exposeFunction('__cspViolation', (v) => violations.push(v));
    await page.addInitScript(() => {
      document.addEventListener('securitypolicyviolation', (e) => window.__cspViolation(`${e.violatedDirective} ${e.blockedURI} ${e.sourceFile}:${e.lineNumber}`));
      window.__frames = [];
      document.addEventListener('frame', (e) => window.__frames.push({ face: e.detail.face, aus: e.detail.aus?.length ?? 0 }));
    });
    await page.goto(server.url('/'));
    await page.waitForFunction(() => /^Ready|failed/.test(document.getElementById('status').textContent), null, { timeout: 120_000 });
    assert.match(await page.textContent('#status'), /^Ready \(pipeline in a worker/, 'the models load in the worker under the CSP');
  });

  after(async () => {
    await browser?.close();
    server?.close();
    if (tmp) rmSync(tmp, { recursive: true, force: true });
  });

  const errorText = () => page.textContent('#error');
  async function dropVideo(name) {
    await page.evaluate(() => { document.getElementById('error').textContent = ''; document.getElementById('error').hidden = true; document.getElementById('result').hidden = true; });
    await page.setInputFiles('#video-file', p(name));
    await page.waitForFunction(() => document.getElementById('progress').hidden && (document.getElementById('error').textContent || !document.getElementById('result').hidden), null, { timeout: 120_000 });
    await page.waitForTimeout(100); // a NO_FACE message comes right after the result
    return { error: await errorText(), result: await page.evaluate(() => (document.getElementById('result').hidden ? null : document.getElementById('result-text').textContent)) };
  }

  test('the live camera runs under the strict CSP: worker, WASM core and AU model', async () => {
    await page.click('#start');
    await page.waitForFunction(() => window.__frames.filter((f) => f.face && f.aus === 24).length >= 10, null, { timeout: 120_000 });
    await page.click('#stop');
    const frames = await page.evaluate(() => window.__frames);
    assert.ok(frames.filter((f) => f.face).length >= 10, `${frames.length} live frames`);
    assert.match(await page.textContent('#status'), /Camera stopped/);
  });

  test('bad videos show a specific message each; a 1x1 and a 4K clip process; a good video processes after', async () => {
    const cases = [
      ['empty.mp4', /^"empty\.mp4" is empty\.$/],
      ['text.mp4', /^"text\.mp4" is not a video: the file contains text\.$/],
      ['cut-index.mp4', /^"cut-index\.mp4" is truncated or incomplete: its index \(the MP4 "moov" box\) is missing/],
      ['cut-data.mp4', /^"cut-data\.mp4" is truncated: its header describes 1\.0 s of video, but the file ends before the first frame\.$/],
      ['cut-late.mp4', /^"cut-late\.mp4" is truncated: its header describes 4\.0 s of video, but the file ends after \d\.\d s \(\d+ frames\)\.$/],
      ['audio.mp4', /^"audio\.mp4" has no video track \(only audio\)\.$/],
      ['mpeg4.mp4', /^"mpeg4\.mp4" uses a video codec this browser cannot decode \(.+\)\. Convert it to H\.264 MP4 or VP9 WebM\.$/],
      ['prores.mov', /^"prores\.mov" uses a video codec this browser cannot decode \(prores\)\./],
    ];
    for (const [name, pattern] of cases) {
      const { error, result } = await dropVideo(name);
      assert.match(error, pattern, name);
      assert.equal(result, null, `${name}: no result`);
    }
    // Processed, with the no-face message beside the result.
    let r = await dropVideo('noface.mp4');
    assert.match(r.error, /^No face was found in any of the 10 frames of this video\.$/);
    assert.match(r.result, /noface\.mp4: 10 frames \(320×240/);
    r = await dropVideo('one-pixel.webm');
    assert.match(r.error, /^No face was found in any of the 3 frames/);
    assert.match(r.result, /3 frames \(1×1,/);
    r = await dropVideo('4k.mp4');
    assert.equal(r.error, '');
    assert.match(r.result, /4k\.mp4: 3 frames \(3840×2160, 10\.00 fps\).* Face in 3 frames\./);
    // Still usable: a good video processes.
    r = await dropVideo('face.mp4');
    assert.equal(r.error, '');
    const faces = Number(/Face in (\d+) frames/.exec(r.result)?.[1]);
    assert.match(r.result, /face\.mp4: 10 frames \(640×480/);
    assert.ok(faces >= 8, r.result);
    // The same file chosen again (a second export of it) processes again.
    const again = await dropVideo('face.mp4');
    assert.equal(again.error, '');
    assert.match(again.result ?? '', /face\.mp4: 10 frames \(640×480/, 'the same file a second time');
  });

  test('bad avatars show a specific message each; the default avatar stays; a good one loads after', async () => {
    const shown = () => page.evaluate(() => {
      const rig = document.getElementById('avatar').rig;
      return { supported: rig?.supported.length ?? 0, pick: document.getElementById('avatar-pick').value, info: document.getElementById('avatar-info').textContent };
    });
    const before = await shown();
    assert.equal(before.supported, 24, 'the default avatar binds all 24 AUs');
    const cases = [
      ['not-a-glb.glb', /^The avatar "not-a-glb\.glb" is not a glTF 3D model \(\.glb or \.gltf\)\./],
      ['no-morphs.glb', /^The avatar "no-morphs\.glb" has no morph targets \(blend shapes\), so its face cannot move\./],
      ['truncated.glb', /^The avatar "truncated\.glb" is a truncated GLB file: its header says \d+ bytes, but the file has only \d+\./],
      ['huge.glb', /^The avatar "huge\.glb" is 65\.0 MB; avatars are limited to 64\.0 MB\.$/],
    ];
    for (const [name, pattern] of cases) {
      await page.evaluate(() => { document.getElementById('error').textContent = ''; });
      await page.setInputFiles('#avatar-file', p(name));
      await page.waitForFunction(() => document.getElementById('error').textContent, null, { timeout: 30_000 });
      assert.match(await errorText(), pattern, name);
      assert.deepEqual(await shown(), before, `${name}: the default avatar is still shown`);
    }
    await page.setInputFiles('#avatar-file', p('own.glb'));
    await page.waitForFunction(() => /Avatar "own\.glb" loaded/.test(document.getElementById('status').textContent), null, { timeout: 30_000 });
    assert.equal((await shown()).supported, 3);
    await page.selectOption('#avatar-pick', 'default');
    await page.waitForFunction(() => document.getElementById('avatar').rig?.supported.length === 24, null, { timeout: 30_000 });
  });

  test('a 10-minute video (6,000 frames) processes with the page\'s memory bounded', { timeout: 420_000 }, async (t) => {
    const clip = tenMinuteClip(tmp);
    const worker = page.workers().find((w) => /aumotionWorker/.test(w.url()));
    assert.ok(worker, 'the pipeline worker');
    const sample = async () => {
      await Promise.all([page.evaluate(() => globalThis.gc?.()), worker.evaluate(() => globalThis.gc?.())]);
      const m = await page.evaluate(async () => {
        const ua = await performance.measureUserAgentSpecificMemory();
        const js = (scope) => ua.breakdown.filter((b) => b.types.includes('JavaScript') && b.attribution.some((a) => a.scope === scope)).reduce((s, b) => s + b.bytes, 0);
        return { page: performance.memory.usedJSHeapSize, worker: js('DedicatedWorkerGlobalScope'), text: document.getElementById('progress-text').textContent };
      });
      return { done: Number(/^(\d+) \//.exec(m.text)?.[1] ?? 0), page: m.page, worker: m.worker, rss: rendererRss(tag) };
    };
    const samples = [await sample()];
    const t0 = performance.now();
    await page.evaluate(() => { document.getElementById('error').textContent = ''; document.getElementById('result').hidden = true; });
    await page.setInputFiles('#video-file', clip);
    let finished = false;
    const done = page.waitForSelector('#result:not([hidden])', { timeout: 400_000 }).finally(() => { finished = true; });
    while (!finished) {
      await Promise.race([done.catch(() => {}), new Promise((r) => setTimeout(r, 3000))]);
      if (!finished) samples.push(await sample());
    }
    await done;
    const secs = (performance.now() - t0) / 1000;
    const result = await page.textContent('#result-text');
    assert.match(result, /ten-minutes\.mp4: 6000 frames \(320×240, 10\.00 fps\)/);
    const faces = Number(/Face in (\d+) frames/.exec(result)?.[1]);
    assert.ok(faces >= 5900, result);
    const final = await sample();

    // After the first minute of video (frame 600), against the first sample past it:
    // - The page's JS heap holds only progress state: flat (< 8 MB; measured +0.3 MB).
    // - The worker's JS bytes (measureUserAgentSpecificMemory: its heap and its array buffers)
    //   include the TrackRecording: 716 bytes a frame in a Float32Array whose capacity doubles
    //   (1,024 rows = 0.7 MB at frame 600, 8,192 rows = 5.9 MB at 6,000). What grows beyond that
    //   capacity must stay under 5 MB (measured ~2.5 MB); a leaked JS object per frame (a track frame
    //   with its landmarks, ~2 kB) would add ~11 MB.
    // - The renderer processes' RSS (worker, WASM memories, WebCodecs, SwiftShader) still ramps up
    //   to a plateau over the first ~1,000 frames (decoder and GPU pools) and moves by tens of MB
    //   with the allocator: its peak and its median over the last third stay within 256 MB of the
    //   base (measured: peaks +50-105 MB, late medians -20 to +100 MB; tighter bounds were flaky
    //   on this shared machine, and 256 MB is still well under the smallest leak). What this guards
    //   against is a browser media object kept per frame - a VideoFrame/VideoSample not closed
    //   (320x240 I420: 115 kB) or an RGBA copy (307 kB): 0.6-1.7 GB over the 5,400 frames. Smaller
    //   per-frame leaks in the WASM core or onnxruntime are pinned down by pipeline-soak.test.js
    //   (the same code in Node: RSS within 8 MB over 4,000 frames), JS ones by the worker bound.
    // Only complete samples count (the browser's memory breakdown can miss a scope now and then):
    // a bound computed on zeros would pass without measuring anything.
    const complete = (s) => s.page > 0 && s.worker > 0 && s.rss > 0;
    const later = samples.filter((s) => s.done >= 600 && complete(s));
    assert.ok(later.length >= 3, `${later.length} complete samples after the first minute (the clip ran in ${secs.toFixed(0)} s; all: ${JSON.stringify(samples.slice(0, 3))})`);
    const base = later[0], peak = (key) => Math.max(...later.map((s) => s[key]));
    const capacity = (frames) => 256 * 2 ** Math.max(0, Math.ceil(Math.log2(frames / 256))) * 716;
    const recording = capacity(6000) - capacity(base.done);
    const lastThird = later.slice(Math.floor((later.length * 2) / 3)).map((s) => s.rss).sort((a, b) => a - b);
    const growth = {
      page: peak('page') - base.page,
      worker: peak('worker') - base.worker - recording,
      rssPeak: peak('rss') - base.rss,
      rssLate: lastThird[lastThird.length >> 1] - base.rss,
    };
    const line = samples.map((s) => `${s.done}:${mb(s.page)}/${mb(s.worker)}/${mb(s.rss)}`).join(' ');
    t.diagnostic(`10-minute video: ${secs.toFixed(0)} s (${(6000 / secs).toFixed(0)} frames/s), face in ${faces}; ${later.length} samples from frame ${base.done}: ` +
      `page JS heap ${mb(base.page)} -> peak ${mb(peak('page'))} MB; worker JS ${mb(base.worker)} -> peak ${mb(peak('worker'))} MB (recording capacity +${mb(recording)} MB); ` +
      `renderer RSS ${mb(base.rss)} -> peak ${mb(peak('rss'))} MB, last-third median ${mb(base.rss + growth.rssLate)} MB; ` +
      `after the result: page ${mb(final.page)}, worker ${mb(final.worker)}, RSS ${mb(final.rss)} MB`);
    t.diagnostic(`samples (frame:page/worker/rss MB): ${line}`);
    assert.ok(growth.page < 8 * MiB, `page JS heap grew ${mb(growth.page)} MB`);
    assert.ok(growth.worker < 5 * MiB, `worker JS grew ${mb(growth.worker)} MB beyond the recording's ${mb(recording)} MB`);
    assert.ok(growth.rssPeak < 256 * MiB, `renderer RSS peak grew ${mb(growth.rssPeak)} MB`);
    assert.ok(growth.rssLate < 256 * MiB, `renderer RSS over the last third grew ${mb(growth.rssLate)} MB`);
  });

  test('nothing left the origin, nothing was uploaded, no CSP violation, no uncaught error', () => {
    assert.ok(requests.length > 5, `${requests.length} requests recorded`);
    assert.deepEqual(foreign, [], 'requests outside the page\'s origin');
    assert.deepEqual(nonGet, [], 'requests that are not plain GETs (an upload)');
    assert.deepEqual(sockets, [], 'WebSockets');
    assert.deepEqual(violations, [], 'CSP violations (securitypolicyviolation events)');
    assert.deepEqual(consoleErrors.filter((m) => /Content.Security.Policy|Refused to/i.test(m)), [], 'CSP errors in the console');
    assert.deepEqual(pageErrors, [], 'uncaught errors in the page');
    // The server saw only GETs of the build's own files.
    assert.ok(server.responses.every((r) => r.status === 200 || r.path === '/favicon.ico'), JSON.stringify(server.responses.filter((r) => r.status !== 200)));
  });
});
