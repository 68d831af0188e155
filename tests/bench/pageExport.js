// The page's video export as a user gets it (issue 15: at least 10x real time at 640x480): the app
// built by vite as it ships, a 640x480 clip dropped on its file input, every frame decoded with
// WebCodecs and tracked by the pipeline in the app's worker, then the .glb downloaded (the default
// avatar with the animation). The video's time is the one the app itself reports (from the drop to
// its result, web/src/app/main.js showResult); the .glb's from the click to the download.
//
//   const rows = await benchPageExport(clipPaths, { runs: 4 });
import { spawnSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { basename, join } from 'node:path';
import { ROOT } from '../helpers/fixtures.js';
import { launchChromium, serveRepo } from '../helpers/browser.js';
import { stats } from './stages.js';

export const EXPORT_WIDTH = 640, EXPORT_HEIGHT = 480;

/** `clip` letterboxed to 640x480 as H.264 MP4 at its own frame rate (what a webcam recording is). */
function letterboxed(clip, dir) {
  const out = join(dir, `${basename(clip).replace(/\.[^.]+$/, '')}-640x480.mp4`);
  const fit = `scale=${EXPORT_WIDTH}:${EXPORT_HEIGHT}:force_original_aspect_ratio=decrease,pad=${EXPORT_WIDTH}:${EXPORT_HEIGHT}:(ow-iw)/2:(oh-ih)/2`;
  const r = spawnSync('ffmpeg', ['-v', 'error', '-y', '-i', clip, '-vf', fit, '-an', '-c:v', 'libx264', '-preset', 'veryfast', '-crf', '20', '-pix_fmt', 'yuv420p', out]);
  if (r.status !== 0) throw new Error(`ffmpeg cannot letterbox ${clip}: ${r.stderr}`);
  return out;
}

/**
 * @param {string[]} clips video paths
 * @param {{ runs?: number }} [opts] drops of each clip (the first after the page is ready; later ones
 *   find the worker's code already compiled, as a second video would)
 * @returns {Promise<{ clip: string, drops: number, frames: number, fps: number, duration: number, first: object, warm: object }[]>}
 *   per clip: `first` and `warm` (medians of the later runs) with videoSeconds, glbMs and the ×
 *   real time of the video alone (`videoX`) and of the export (`exportX`: video + .glb)
 */
export async function benchPageExport(clips, { runs = 4 } = {}) {
  const tmp = mkdtempSync(join(tmpdir(), 'aumotion-page-export-'));
  const site = join(tmp, 'site');
  let server, browser;
  try {
    const { build } = await import('vite');
    await build({ configFile: join(ROOT, 'web', 'vite.config.js'), logLevel: 'error', build: { outDir: site, emptyOutDir: true } });
    const inputs = clips.map((c) => letterboxed(c, tmp));
    server = await serveRepo({}, { root: site });
    browser = await launchChromium();
    const context = await browser.newContext({ acceptDownloads: true });
    const page = await context.newPage();
    await page.goto(server.url('/'));
    await page.waitForFunction(() => /^Ready|failed/.test(document.getElementById('status').textContent), null, { timeout: 120_000 });
    const status = await page.textContent('#status');
    if (!/^Ready \(pipeline in a worker/.test(status)) throw new Error(`page export bench: the app is not ready in a worker (${status})`);
    const rows = [];
    for (let k = 0; k < inputs.length; k++) {
      const times = [];
      for (let i = 0; i < runs; i++) times.push(await dropAndExport(page, inputs[k]));
      const { frames, fps } = times[0];
      const duration = frames / fps;
      const summary = (ts) => {
        const videoSeconds = stats(ts.map((t) => t.seconds)).median, glbMs = stats(ts.map((t) => t.glbMs)).median;
        return { videoSeconds, glbMs, videoX: duration / videoSeconds, exportX: duration / (videoSeconds + glbMs / 1000) };
      };
      rows.push({ clip: basename(clips[k]), drops: runs, frames, fps, duration, first: summary(times.slice(0, 1)), warm: summary(times.slice(1)) });
    }
    await context.close();
    return rows;
  } finally {
    await browser?.close();
    server?.close();
    rmSync(tmp, { recursive: true, force: true });
  }
}

/** One drop of `file` on the page, to its result; then the .glb download. */
async function dropAndExport(page, file) {
  await page.evaluate(() => { document.getElementById('result').hidden = true; });
  await page.setInputFiles('#video-file', file);
  await page.waitForSelector('#result:not([hidden])', { timeout: Number(process.env.PE_TIMEOUT ?? 300_000) });
  const text = await page.textContent('#result-text');
  const m = /: (\d+) frames \(\d+×\d+, ([\d.]+) fps\) in [\d.]+ s — ([\d.]+)× real time/.exec(text);
  if (!m) throw new Error(`page export bench: unexpected result text "${text}"`);
  const t0 = performance.now();
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#dl-glb')]);
  await download.path(); // the file written
  const glbMs = performance.now() - t0;
  // The video's seconds from the app's "× real time" (its seconds are printed to 0.1 s, its ratio to 0.1×).
  const frames = Number(m[1]), fps = Number(m[2]);
  return { frames, fps, seconds: frames / fps / Number(m[3]), glbMs };
}

/** The export must run at least this many times faster than the video plays (issue 15). */
export const GOAL_EXPORT_X = 10;

/**
 * The report's section.
 * @param {ReturnType<typeof benchPageExport> extends Promise<infer R> ? R : never} rows
 * @param {Record<string, number>} pipelineMs per clip: the whole frame (process()) median in Chromium, 1 thread, from the stage table
 */
export function pageExportSection(rows, pipelineMs = {}) {
  if (!rows?.length) return [];
  const f = (v, d = 1) => (v == null || Number.isNaN(v) ? 'n/a' : v.toFixed(d));
  const L = ['## Page video export (the app as it ships)', ''];
  L.push(`The app built by \`vite build\` (web/), a ${EXPORT_WIDTH}×${EXPORT_HEIGHT} H.264 copy of each clip (letterboxed by ffmpeg, its own frame rate) dropped on its file input: mediabunny and WebCodecs decode every frame in the app's worker, the pipeline tracks it there and the result comes back to the page; then "Download .glb" builds the default avatar with the animation (tests/bench/pageExport.js). ` +
    `Video = the app's own "× real time" (from the drop to its result); export = the clip's duration ÷ (the video's time + the .glb's). The first drop follows the page's load (its code still compiling as it first runs); "later drops" = the median of the next ${rows[0].drops - 1} drops of the same file. Goal: export ≥ ${GOAL_EXPORT_X}× real time.`, '');
  L.push('| clip (640×480) | frames | fps | first drop: video × / .glb ms / export × | later drops: video × / .glb ms / export × | per frame in the export ms | the pipeline alone ms | goal |');
  L.push('|---|---|---|---|---|---|---|---|');
  for (const r of rows) {
    const perFrame = (1000 * r.warm.videoSeconds) / r.frames;
    L.push(`| ${r.clip} | ${r.frames} | ${f(r.fps, 2)} | ${f(r.first.videoX)}× / ${f(r.first.glbMs, 0)} / ${f(r.first.exportX)}× | ${f(r.warm.videoX)}× / ${f(r.warm.glbMs, 0)} / ${f(r.warm.exportX)}× | ${f(perFrame, 2)} | ${f(pipelineMs[r.clip], 2)} | ${r.warm.exportX >= GOAL_EXPORT_X ? 'met' : 'missed'} |`);
  }
  const met = rows.filter((r) => r.warm.exportX >= GOAL_EXPORT_X);
  const over = rows.map((r) => (1000 * r.warm.videoSeconds) / r.frames - (pipelineMs[r.clip] ?? NaN)).filter(Number.isFinite);
  const glb = rows.map((r) => r.warm.glbMs);
  const span = (xs, d) => (Math.min(...xs).toFixed(d) === Math.max(...xs).toFixed(d) ? Math.min(...xs).toFixed(d) : `${Math.min(...xs).toFixed(d)}–${Math.max(...xs).toFixed(d)}`);
  const longest = rows.reduce((a, b) => (b.frames > a.frames ? b : a));
  L.push('', `"Per frame in the export" = the video's time ÷ its frames (what opening the file and the first detection cost included); "the pipeline alone" = process() on the same frames in the stage table above, with no decoding beside it. ` +
    `Later drops meet the goal on ${met.length} of ${rows.length} clips. ` +
    (over.length ? `The export spends ${span(over, 2)} ms a frame beyond the pipeline: the frame's decode (on the same cores; in this thread, mediabunny feeding the decoder), its copy into the core (its own I420 bytes: faceTracker.js loadVideoFrame), the worker's messages and the page's \`frame\` events, and per video the file's opening and the first detection. ` : '') +
    `The .glb adds ${span(glb, 0)} ms whatever the length, so the shortest clips fall furthest below the goal (the longest, ${longest.clip}, ${longest.frames} frames: ${f(longest.warm.exportX)}×).`, '');  return L;
}
