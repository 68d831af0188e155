// End to end in headless Chromium, on the production build of the page (npm run build):
// a fake camera fed from a real clip animates the avatar and records a take (its .glb re-imports in
// three.js and Blender with one key per camera frame); a dropped video gives a .glb that
// gltf-validator accepts with one key per video frame, plus the .json and .csv; the page asks for
// nothing outside its own origin. Screenshots land in tests/output/ (look at them).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT, SHARED, SKIP_SHARED, SKIP_FFMPEG } from './helpers/fixtures.js';
import { SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';
import { glbJson, validateGlb } from './helpers/gltf.js';
import { SKIP_BLENDER, blenderReport } from './helpers/blender.js';

const OUT = join(ROOT, 'tests', 'output');
const CAMERA_CLIP = 'liveportrait_driving--d0.mp4';
const DROP_CLIP = 'pyfeat_testdata--face_noface.mp4'; // a face, then none: exercises the no-face marks
const skip = SKIP_CHROMIUM || SKIP_FFMPEG || SKIP_SHARED;

function frameCount(path) {
  const r = spawnSync('ffprobe', ['-v', 'error', '-select_streams', 'v:0', '-count_packets', '-show_entries', 'stream=nb_read_packets', '-of', 'csv=p=0', path], { encoding: 'utf8' });
  return Number(r.stdout.trim());
}

/** The static site, built by the command users run (`npm run build`, into `outDir` instead of dist/). */
function buildSite(outDir) {
  const r = spawnSync('npm', ['run', 'build', '--', '--outDir', outDir, '--logLevel', 'error'], { cwd: ROOT, encoding: 'utf8' });
  assert.equal(r.status, 0, `npm run build: ${r.stderr}`);
}

test('the page: live camera drives the avatar; a dropped video downloads a valid animated .glb', { skip, timeout: 900_000 }, async () => {
  const tmp = mkdtempSync(join(tmpdir(), 'aumotion-e2e-'));
  mkdirSync(OUT, { recursive: true });
  const site = join(tmp, 'site');
  buildSite(site);
  const y4m = join(tmp, 'camera.y4m');
  const ff = spawnSync('ffmpeg', ['-v', 'error', '-y', '-i', join(SHARED, 'videos', CAMERA_CLIP), '-t', '3', '-vf', 'scale=640:480,fps=25', '-pix_fmt', 'yuv420p', y4m]);
  assert.equal(ff.status, 0, String(ff.stderr));
  const server = await serveRepo({}, { root: site });
  const browser = await launchChromium(['--use-fake-device-for-media-stream', '--use-fake-ui-for-media-stream', `--use-file-for-fake-video-capture=${y4m}`]);
  const origin = new URL(server.url('/')).origin;
  const foreign = [], pageErrors = [];
  try {
    const context = await browser.newContext({ acceptDownloads: true, viewport: { width: 1280, height: 1100 } });
    await context.grantPermissions(['camera'], { origin });
    const page = await context.newPage();
    page.on('request', (r) => { if (!r.url().startsWith(origin) && !/^(data|blob):/.test(r.url())) foreign.push(r.url()); });
    page.on('pageerror', (e) => pageErrors.push(e.message));
    await page.addInitScript(() => {
      window.__frames = [];
      document.addEventListener('frame', (e) => {
        const rig = e.target.rig;
        window.__frames.push({ source: e.detail.source, time: e.detail.time, face: e.detail.face, aus: e.detail.aus, landmarks: e.detail.landmarks?.length ?? 0, influences: rig ? rig.meshes.flatMap((m) => Array.from(m.morphTargetInfluences)) : null });
      });
    });
    await page.goto(server.url('/'));
    await page.waitForFunction(() => /^Ready/.test(document.getElementById('status').textContent), null, { timeout: 120_000 });
    assert.match(await page.textContent('#status'), /worker/, 'the pipeline runs in a Web Worker');

    // ---- live ----
    await page.click('#start');
    await page.waitForFunction(() => window.__frames.filter((f) => f.face).length >= 40, null, { timeout: 180_000 });
    await page.screenshot({ path: join(OUT, 'page-live.png') });
    const frames = await page.evaluate(() => window.__frames);
    const withFace = frames.filter((f) => f.source === 'camera' && f.face && f.influences);
    assert.ok(withFace.length >= 40, `${withFace.length} live frames with a face`);
    assert.ok(withFace.every((f) => f.landmarks === 136 && f.aus.length === 24), 'frame events carry an AumotionFrame: 68 interleaved (x, y) landmarks, 24 AUs');
    // The morph influences follow the clip: some target moves by more than 0.1 over 40 frames.
    const n = withFace[0].influences.length;
    let range = 0;
    for (let k = 0; k < n; k++) {
      const v = withFace.map((f) => f.influences[k]);
      range = Math.max(range, Math.max(...v) - Math.min(...v));
    }
    assert.ok(range > 0.1, `largest morph influence range over the live frames: ${range.toFixed(3)}`);

    const download = async (button) => {
      const [d] = await Promise.all([page.waitForEvent('download'), page.click(button)]);
      return readFileSync(await d.path());
    };

    // ---- a live take: Record, ~2 s of camera frames, Stop recording; it downloads like a video's result ----
    const before = await page.evaluate(() => window.__frames.length);
    await page.click('#record');
    await page.waitForFunction((n) => window.__frames.length >= n + 40, before, { timeout: 120_000 });
    // The frame events up to the Stop click (not up to when the take's text appears: on a loaded
    // machine more frames arrive in between, and they are not in the take).
    const atStop = await page.evaluate(() => { document.getElementById('record').click(); return window.__frames.length; });
    await page.waitForFunction(() => /^Take: \d+ camera frames/.test(document.getElementById('result-text').textContent), null, { timeout: 60_000 });
    const during = (await page.evaluate(() => window.__frames)).slice(before, atStop).filter((f) => f.source === 'camera');
    const take = JSON.parse((await download('#dl-json')).toString());
    const takeFrames = take.frames.length;
    // The take holds the frames shown while recording (a frame in flight at Record or Stop may fall either side).
    assert.ok(Math.abs(takeFrames - during.length) <= 2, `take ${takeFrames} frames, ${during.length} frame events while recording`);
    assert.ok(takeFrames >= 38, `${takeFrames} frames in the take`);
    console.log(`# take: ${takeFrames} frames, ${during.length} frame events while recording, ${take.frames[takeFrames - 1].time.toFixed(2)} s`);
    assert.equal(take.frames[0].time, 0, 'the take starts at 0');
    const steps = take.frames.slice(1).map((f, i) => f.time - take.frames[i].time);
    assert.ok(steps.every((d) => d > 0), 'times increase');
    // Timed by the camera frames' timestamps: the take's steps are the frame events' steps.
    const eventSteps = new Set(during.slice(1).map((f, i) => Math.round((f.time - during[i].time) / 10)));
    assert.ok(steps.filter((d) => eventSteps.has(Math.round(d * 100))).length >= 0.9 * steps.length, 'the take is timed by the camera frames');
    assert.ok(take.frames.filter((f) => f.face).length >= 0.8 * takeFrames, 'the face is in the take');
    assert.match(take.source.file, /camera take/);
    const takeCsv = (await download('#dl-csv')).toString().trim().split('\n');
    assert.equal(takeCsv.length, takeFrames + 1, 'one CSV row per take frame');
    const takeGlb = await download('#dl-glb');
    const takeReport = await validateGlb(takeGlb);
    assert.equal(takeReport.issues.numErrors, 0, JSON.stringify(takeReport.issues.messages.slice(0, 5)));
    const takeJson = glbJson(takeGlb);
    for (const ch of takeJson.animations[0].channels) assert.equal(takeJson.accessors[takeJson.animations[0].samplers[ch.sampler].input].count, takeFrames, `take keys on ${ch.target.path}: one per camera frame`);
    writeFileSync(join(tmp, 'take.glb'), takeGlb);
    // Re-imported by three.js: GLTFLoader plays the take, the face moves.
    const repo = await serveRepo({ '/take.glb': takeGlb });
    try {
      const p2 = await context.newPage();
      await p2.goto(repo.url('/tests/browser/export-playback.html'));
      await p2.waitForFunction(() => typeof window.playback === 'function');
      const played = await p2.evaluate(([t]) => window.playback('/take.glb', t, 'Head'), [take.frames.map((f) => f.time)]);
      assert.equal(played.clips[0].name, 'aumotion');
      assert.ok(played.clips[0].tracks.every((k) => k.keys === takeFrames), 'three.js: one key per take frame');
      assert.ok(Math.abs(played.clips[0].duration - take.frames[takeFrames - 1].time) < 1e-3, 'three.js: the clip lasts the take');
      await p2.close();
    } finally {
      repo.close();
    }
    await page.click('#stop');

    // ---- video -> animation ----
    const clip = join(SHARED, 'videos', DROP_CLIP);
    const expected = frameCount(clip);
    await page.setInputFiles('#video-file', clip);
    await page.waitForSelector('#result:not([hidden])', { timeout: 600_000 });
    await page.evaluate(() => document.getElementById('playback').play());
    await page.waitForTimeout(1500);
    await page.screenshot({ path: join(OUT, 'page-video.png'), fullPage: true });
    const resultText = await page.textContent('#result-text');
    assert.match(resultText, new RegExp(`${expected} frames`), resultText);
    assert.match(resultText, /without \(marked grey\)/, 'the no-face frames are reported');
    const videoEvents = await page.evaluate(() => window.__frames.filter((f) => f.source === 'video'));
    assert.equal(videoEvents.length, expected, 'one frame event per video frame');
    assert.ok(videoEvents.some((f) => f.face) && videoEvents.some((f) => !f.face));

    const glb = await download('#dl-glb');
    const report = await validateGlb(glb);
    assert.equal(report.issues.numErrors, 0, JSON.stringify(report.issues.messages.slice(0, 5)));
    const json = glbJson(glb);
    const anim = json.animations?.[0];
    assert.ok(anim, 'the .glb has an animation');
    for (const ch of anim.channels) assert.equal(json.accessors[anim.samplers[ch.sampler].input].count, expected, `keys on ${ch.target.path}`);
    assert.ok(anim.channels.some((c) => c.target.path === 'weights') && anim.channels.some((c) => c.target.path === 'rotation'));
    assert.deepEqual(json.extensionsRequired ?? [], [], 'the default .glb needs no extension (Blender opens it)');
    const small = glbJson(await download('#dl-glb-meshopt'));
    assert.ok(small.extensionsRequired?.includes('EXT_meshopt_compression'), 'the meshopt .glb is compressed');

    const doc = JSON.parse((await download('#dl-json')).toString());
    assert.equal(doc.frames.length, expected);
    assert.ok(doc.frames.some((f) => f.face) && doc.frames.some((f) => !f.face));
    const csv = (await download('#dl-csv')).toString().trim().split('\n');
    assert.equal(csv.length, expected + 1);
    assert.equal(csv[0].split(',').length, 3 + 24 + 3);
    await context.close();
    if (!SKIP_BLENDER) {
      // Re-imported by Blender: the take's 24 shape-key curves and the head rotation, one key per camera frame.
      const report = blenderReport(join(tmp, 'take.glb'));
      const curves = Object.values(report.objects.Face?.shape_key_curves ?? {});
      assert.equal(curves.length, 24, 'Blender: 24 shape-key curves');
      assert.ok(curves.every((c) => c.keys === takeFrames), 'Blender: one key per take frame');
      assert.ok(Object.keys(report.objects.Head?.curves ?? {}).some((k) => k.startsWith('rotation_quaternion')), 'Blender: the head rotation');
    }
  } finally {
    await browser.close();
    server.close();
    rmSync(tmp, { recursive: true, force: true });
  }
  assert.deepEqual(foreign, [], 'the page asked for nothing outside its origin');
  assert.deepEqual(pageErrors, [], 'no uncaught errors in the page');
});
