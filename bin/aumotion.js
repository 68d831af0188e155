#!/usr/bin/env node
// aumotion command line: `track`, `export` and `bench` (see USAGE).
// Exit codes: 0 all inputs processed, 1 at least one input failed (others still written), 2 usage.
import { mkdirSync, readdirSync, readFileSync, renameSync, rmSync, statSync, writeFileSync } from 'node:fs';
import { setFlagsFromString } from 'node:v8';
import { availableParallelism } from 'node:os';
import { basename, extname, join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import { createAumotion } from '../web/src/pipeline.js';
import { startInputWhile, trackFile } from '../web/src/node/trackFile.js';
import { trackFiles } from '../web/src/node/trackPool.js';
import { loadClip, measureThroughput, syntheticClip } from '../web/src/node/throughput.js';
import { parseTrackDocument } from '../web/src/trackExport.js';
import { AumotionError, asAumotionError, fromErrorData } from '../web/src/aumotionError.js';

// Optimise a WebAssembly function only once it has run a while (V8's tiering budget 100 M instead of
// its 1.8 M default): otherwise onnxruntime-web's start-up code, which runs once, is recompiled by the
// optimising compiler, and the process waits for that compile before it can exit. Measured on a 2-core
// machine (`node tests/bench/cli_vs_mediapipe.mjs`, 4 clips, median of 3): one-frame `track` 1089 ->
// 715 ms, the four clips 0.61x -> 0.49x MediaPipe's native build. Budgets of 20, 50, 100, 200 and 500 M
// were timed on a one-frame, 63-, 72-, 78- and 200-frame clip (5 runs each): 20 M left the one-frame run
// at 1.0-1.3 s, 50-500 M all gave 0.7-0.85 s, and 100 M had the lowest medians on the longer clips;
// `aumotion bench` per frame 3.5 ms at 20 M, 3.4-3.9 ms at 100 M (3 runs), 3.8 ms at 200 M. Set before any WASM is
// compiled (the modules compile when the pipeline is created, not when imported); process-wide, so the
// --jobs workers share it.
setFlagsFromString('--wasm-tiering-budget=100000000');

const HELP = {
  track: `aumotion track <image|video|folder>... [-o out.json | -o dir/] [--csv] [--jobs N]
  Tracks 68 landmarks, head pose and 24 action units in every frame (decoded with ffmpeg).
  One input: JSON to -o FILE (or stdout). Several inputs or a folder (its images and videos, not
  recursive, sorted by name): -o DIR/ gets DIR/<basename>.json each.
  --csv      also write a CSV table beside each JSON (out.json -> out.csv, DIR/<basename>.csv)
  --jobs N   inputs tracked in parallel, one worker thread each (default: the cores, at most the inputs)`,
  export: `aumotion export <video|track.json> -o out.glb|out.vrma [--avatar avatar.glb] [--mirror] [--compress meshopt]
  Tracks the video (or reads an \`aumotion track\` JSON) and writes the avatar with one glTF
  animation: morph-target weights and head rotation, one key per video frame.
  -o out.vrma    a VRM Animation instead (VRMC_vrm_animation), for VRM avatars: neck and head
                 rotation and the VRM preset + ARKit-named expressions, one key per video frame;
                 any VRM plays it, so it takes no --avatar
  --avatar FILE  a .glb with ARKit-style morph targets (default: the package's aumotion-head.glb)
  --mirror       the avatar as the subject's reflection (left and right swapped)
  --compress M   none (default: plain glTF, opens in Blender and every glTF tool) or meshopt
                 (EXT_meshopt_compression: several times smaller, for three.js/Babylon.js)`,
  bench: `aumotion bench [video] [--json]
  Throughput of the whole pipeline (detector/tracker, pose, AU model; one thread, frames already
  decoded) on up to 150 frames of the video letterboxed to 640x480: frames/s and x real time.
  Without a video: a synthetic test pattern with no face (detector on every frame, no AU model).
  --json   machine-readable output`,
};
const USAGE = `usage:\n${Object.values(HELP).map((h) => '  ' + h.split('\n')[0]).join('\n')}\n  aumotion <command> --help`;

const VALUE_FLAGS = { '-o': 'out', '--out': 'out', '--avatar': 'avatar', '--jobs': 'jobs', '-j': 'jobs', '--compress': 'compress' };
const BOOL_FLAGS = { '--csv': 'csv', '--mirror': 'mirror', '--json': 'json', '-h': 'help', '--help': 'help' };
const OPTIONS = { track: ['out', 'csv', 'jobs'], export: ['out', 'avatar', 'mirror', 'compress'], bench: ['json'] };
const MEDIA_EXT = /\.(mp4|m4v|mov|mkv|webm|avi|mpe?g|wmv|flv|ogv|3gp|gif|jpe?g|png|bmp|webp|tiff?)$/i;

// A mistake on the command line: exit 2 and the usage text (any other AumotionError: exit 1).
class UsageError extends AumotionError {
  constructor(message) { super('BAD_ARGUMENT', message); }
}

/** One line per failure: the message (it names the file), then the code in brackets for scripts. */
function errorLine(err) {
  const e = asAumotionError(err);
  return `aumotion: ${e.message} [${e.code}]`;
}

function parseArgs(argv) {
  const [command, ...rest] = argv;
  const args = { command, inputs: [] };
  for (let i = 0; i < rest.length; i++) {
    const a = rest[i];
    if (VALUE_FLAGS[a]) {
      if (i + 1 >= rest.length) throw new UsageError(`${a} needs a value`);
      args[VALUE_FLAGS[a]] = rest[++i];
    } else if (BOOL_FLAGS[a]) args[BOOL_FLAGS[a]] = true;
    else if (a.startsWith('-') && a !== '-') throw new UsageError(`unknown option ${a}`);
    else args.inputs.push(a);
  }
  return args;
}

function isDir(path) {
  try {
    return statSync(path).isDirectory();
  } catch {
    return false;
  }
}

/** Inputs with folders replaced by their media files (not recursive, sorted); empty folders are errors. */
function expandInputs(inputs) {
  const files = [], errors = [];
  for (const input of inputs) {
    if (!isDir(input)) {
      files.push(input);
      continue;
    }
    const inside = readdirSync(input).filter((n) => !n.startsWith('.') && MEDIA_EXT.test(n)).sort()
      .map((n) => join(input, n)).filter((p) => !isDir(p));
    if (!inside.length) errors.push(new AumotionError('EMPTY', `${input}: no images or videos in this folder`));
    files.push(...inside);
  }
  return { files, errors, hadFolder: inputs.some(isDir) };
}

/** Where each input's JSON goes: paths, or null for stdout. */
function outputPaths(files, out, toDir) {
  if (!toDir) return [out ?? null];
  const paths = files.map((f) => join(out, `${basename(f, extname(f))}.json`));
  const twice = paths.find((p, i) => paths.indexOf(p) !== i);
  if (twice) throw new UsageError(`two inputs would both write ${twice}: rename one`);
  return paths;
}

/** A progress line on stderr when it is a terminal; `note` prints a message above it. */
function progress(names) {
  const note = (msg) => process.stderr.write(`${process.stderr.isTTY ? `\r${' '.repeat(78)}\r` : ''}${msg}\n`);
  if (!process.stderr.isTTY) return { update() {}, end() {}, note };
  const state = names.map(() => [0, 0]);
  let last = 0;
  const draw = (label, frac) => {
    const bar = '#'.repeat(Math.round(Math.min(1, frac) * 30)).padEnd(30, '.');
    process.stderr.write(`\r${label} [${bar}]`.padEnd(78));
  };
  return {
    update(i, done, total) {
      state[i] = [done, total];
      if (Date.now() - last < 100) return;
      last = Date.now();
      const frac = state.reduce((s, [d, t]) => s + (t ? Math.min(1, d / t) : 0), 0) / names.length;
      draw(names.length === 1 ? `${basename(names[0])} ${done}/${total || '?'}` : `${names.length} files`, frac);
    },
    end() {
      process.stderr.write(`\r${' '.repeat(78)}\r`);
    },
    note,
  };
}

async function track(args) {
  if (!args.inputs.length) throw new UsageError('track needs at least one input file or folder');
  const { files, errors, hadFolder } = expandInputs(args.inputs);
  const toDir = args.out != null && (args.out.endsWith('/') || isDir(args.out) || files.length > 1 || hadFolder);
  if ((files.length > 1 || hadFolder) && !toDir) throw new UsageError('several inputs or a folder need -o DIR/');
  if (args.csv && !args.out) throw new UsageError('--csv needs -o');
  const jobs = args.jobs === undefined ? availableParallelism() : Number(args.jobs);
  if (!Number.isInteger(jobs) || jobs < 1) throw new UsageError('--jobs needs a whole number >= 1');
  const outs = outputPaths(files, args.out, toDir);
  if (toDir) mkdirSync(args.out, { recursive: true });
  errors.forEach((e) => process.stderr.write(`${errorLine(e)}\n`));
  let failed = errors.length;
  if (!files.length) return 1;
  const bar = progress(files);
  await trackFiles(files, {
    jobs, csv: args.csv, onProgress: bar.update,
    onDone(i, r) {
      if (r.error) {
        failed++;
        bar.note(errorLine(fromErrorData(r.error)));
      } else {
        if (!outs[i]) process.stdout.write(r.json + '\n');
        else {
          writeFileSync(outs[i], r.json);
          if (r.csv) writeFileSync(outs[i].replace(/(\.json)?$/i, '.csv'), r.csv);
        }
        // Written (frames without a face are data too), but said, so an empty result is not a surprise.
        if (r.frames && !r.framesWithFace) bar.note(`aumotion: ${files[i]}: note: no face was found in ${r.frames === 1 ? 'the image' : `any of its ${r.frames} frames`}`);
      }
    },
  });
  bar.end();
  return failed ? 1 : 0;
}

/** Writes `bytes` to `path` through a temporary file, so a failure leaves no partial output. */
function writeAtomic(path, bytes) {
  const tmp = `${path}.tmp-${process.pid}`;
  try {
    writeFileSync(tmp, bytes);
    renameSync(tmp, path);
  } catch (err) {
    rmSync(tmp, { force: true });
    throw err;
  }
}

async function trackForExport(input) {
  if (/\.json$/i.test(input)) return parseTrackDocument(readFileSync(input, 'utf8'));
  // The input probed and decoding while the pipeline loads.
  const { opened, loaded: pipeline } = await startInputWhile(input, () => createAumotion({ au: { threads: 1 } }));
  const bar = progress([input]);
  try {
    return await trackFile(pipeline, input, { opened, onProgress: (done, total) => bar.update(0, done, total) });
  } finally {
    bar.end();
    await pipeline.dispose();
  }
}

async function exportGlb(args) {
  if (args.inputs.length !== 1) throw new UsageError('export needs one video (or track JSON)');
  if (!args.out) throw new UsageError('export needs -o out.glb (or -o out.vrma)');
  if (/\.vrma$/i.test(args.out)) return exportVrma(args);
  args.compress ??= 'none';
  // Loaded lazily: gltf-transform and meshoptimizer are only needed here (importing them costs
  // `track` ~30 ms of its start-up).
  const { COMPRESSION } = await import('../web/src/gltfPackaging.js');
  if (!COMPRESSION.includes(args.compress)) throw new UsageError(`--compress takes ${COMPRESSION.join(' or ')}`);
  const { exportAnimationGlb, inspectAvatar } = await import('../web/src/animationExporter.js');
  // A file: URL, read by the avatar binding (avatarBinding.js): a folder or a file over the size
  // limit is refused before it is read. Undefined: the package's avatar.
  const avatar = args.avatar ? pathToFileURL(resolve(args.avatar)) : undefined;
  try {
    await inspectAvatar(avatar); // a bad avatar fails before the video is tracked
  } catch (err) {
    const e = asAumotionError(err);
    throw new AumotionError(e.code, `${args.avatar ?? 'the default avatar'}: ${e.message}`, { cause: err });
  }
  const doc = await trackForExport(args.inputs[0]);
  if (doc.frames.length && !doc.frames.some((f) => f.face)) {
    throw new AumotionError('NO_FACE', `${args.inputs[0]}: no face was found in any of its ${doc.frames.length} frames, so there is nothing to animate (nothing written)`);
  }
  const glb = await exportAnimationGlb({ avatar, frames: doc.frames, fps: doc.source?.fps, mirror: !!args.mirror, compress: args.compress });
  writeAtomic(args.out, glb);
  process.stderr.write(`${args.out}: ${doc.frames.length} frames (${doc.summary?.framesWithFace ?? '?'} with a face), ${(glb.length / 1e6).toFixed(2)} MB\n`);
  return 0;
}

/** `export -o out.vrma`: a VRM Animation (vrmaExporter.js), for any VRM avatar. */
async function exportVrma(args) {
  if (args.avatar) throw new UsageError('a .vrma plays on any VRM avatar: it takes no --avatar (-o out.glb exports a glTF avatar)');
  if (args.compress && args.compress !== 'none') throw new UsageError('a .vrma is not compressed: --compress is for a .glb');
  const { exportAnimationVrma } = await import('../web/src/vrmaExporter.js');
  const doc = await trackForExport(args.inputs[0]);
  if (doc.frames.length && !doc.frames.some((f) => f.face)) {
    throw new AumotionError('NO_FACE', `${args.inputs[0]}: no face was found in any of its ${doc.frames.length} frames, so there is nothing to animate (nothing written)`);
  }
  const vrma = await exportAnimationVrma({ frames: doc.frames, fps: doc.source?.fps, mirror: !!args.mirror });
  writeAtomic(args.out, vrma);
  process.stderr.write(`${args.out}: VRM Animation, ${doc.frames.length} frames (${doc.summary?.framesWithFace ?? '?'} with a face), ${(vrma.length / 1e6).toFixed(2)} MB\n`);
  return 0;
}

function benchTable(r) {
  const rows = [
    ['clip', `${r.clip}, ${r.frames} frames at ${r.width}x${r.height}, ${r.framesWithFace} with a face`],
    ['ms/frame', `${r.msPerFrame.mean.toFixed(2)} mean, ${r.msPerFrame.p50.toFixed(2)} median, ${r.msPerFrame.p95.toFixed(2)} p95 (${r.passes} passes)`],
    ['frames/s', r.fps.toFixed(1)],
    ['x real time', `${r.realtime.toFixed(2)} (at ${+r.clipFps.toFixed(3)} fps, one thread; \`track --jobs\` runs one per core)`],
  ];
  return rows.map(([k, v]) => `${k.padEnd(12)} ${v}`).join('\n');
}

async function bench(args) {
  if (args.inputs.length > 1) throw new UsageError('bench takes at most one video');
  const clip = args.inputs.length ? loadClip(args.inputs[0]) : syntheticClip();
  const r = await measureThroughput(clip);
  process.stdout.write((args.json ? JSON.stringify(r) : benchTable(r)) + '\n');
  return 0;
}

const COMMANDS = { track, export: exportGlb, bench };

async function main() {
  const args = parseArgs(process.argv.slice(2));
  if (!args.command || args.command === '-h' || args.command === '--help') {
    process.stdout.write(USAGE + '\n');
    return args.command ? 0 : 2;
  }
  const command = COMMANDS[args.command];
  if (!command) throw new UsageError(`unknown command "${args.command}"`);
  if (args.help) {
    process.stdout.write(`usage: ${HELP[args.command]}\n`);
    return 0;
  }
  const foreign = Object.keys(args).find((k) => !['command', 'inputs', ...OPTIONS[args.command]].includes(k));
  if (foreign) throw new UsageError(`${args.command} has no --${foreign} option`);
  return command(args);
}

main().then((code) => { process.exitCode = code; }, (err) => {
  process.stderr.write(`${errorLine(err)}\n${err instanceof UsageError ? USAGE + '\n' : ''}`);
  process.exitCode = err instanceof UsageError ? 2 : 1;
});
