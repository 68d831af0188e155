// End to end in headless Chromium, on the production build of the page (vite build):
// a fake camera fed from a real clip animates the avatar; a dropped video gives a .glb that
// gltf-validator accepts with one key per video frame, plus the .json and .csv; the page asks for
// nothing outside its own origin. Screenshots land in tests/output/ (look at them).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT, SHARED, SKIP_SHARED, SKIP_FFMPEG } from './helpers/fixtures.js';
import { SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';
import { glbJson, validateGlb } from './helpers/gltf.js';

const OUT = join(ROOT, 'tests', 'output');
const CAMERA_CLIP = 'liveportrait_driving--d0.mp4';
const DROP_CLIP = 'pyfeat_testdata--face_noface.mp4'; // a face, then none: exercises the no-face marks
const skip = SKIP_CHROMIUM || SKIP_FFMPEG || SKIP_SHARED;

function frameCount(path) {
  const r = spawnSync('ffprobe', ['-v', 'error', '-select_streams', 'v:0', '-count_packets', '-show_entries', 'stream=nb_read_packets', '-of', 'csv=p=0', path], { encoding: 'utf8' });
  return Number(r.stdout.trim());
}

async function buildSite(outDir) {
  const { build } = await import('vite');
  await build({ configFile: join(ROOT, 'web', 'vite.config.js'), logLevel: 'error', build: { outDir, emptyOutDir: true } });
}

test('the page: live camera drives the avatar; a dropped video downloads a valid animated .glb', { skip, timeout: 900_000 }, async () => {
  const tmp = mkdtempSync(join(tmpdir(), 'aumotion-e2e-'));
  mkdirSync(OUT, { recursive: true });
  const site = join(tmp, 'site');
  await buildSite(site);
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
        window.__frames.push({ source: e.detail.source, face: e.detail.face, aus: e.detail.aus, landmarks: e.detail.landmarks?.length ?? 0, influences: rig ? rig.meshes.flatMap((m) => Array.from(m.morphTargetInfluences)) : null });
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
    assert.ok(withFace.every((f) => f.landmarks === 68 && f.aus.length === 24), 'frame events carry the track schema');
    // The morph influences follow the clip: some target moves by more than 0.1 over 40 frames.
    const n = withFace[0].influences.length;
    let range = 0;
    for (let k = 0; k < n; k++) {
      const v = withFace.map((f) => f.influences[k]);
      range = Math.max(range, Math.max(...v) - Math.min(...v));
    }
    assert.ok(range > 0.1, `largest morph influence range over the live frames: ${range.toFixed(3)}`);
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

    const download = async (button) => {
      const [d] = await Promise.all([page.waitForEvent('download'), page.click(button)]);
      return readFileSync(await d.path());
    };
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
  } finally {
    await browser.close();
    server.close();
    rmSync(tmp, { recursive: true, force: true });
  }
  assert.deepEqual(foreign, [], 'the page asked for nothing outside its origin');
  assert.deepEqual(pageErrors, [], 'no uncaught errors in the page');
});
