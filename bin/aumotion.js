#!/usr/bin/env node
// aumotion command line: `aumotion track <file...> [-o out.json | -o dir/]`.
// Exit codes: 0 all inputs processed, 1 at least one input failed (others still written), 2 usage.
import { mkdirSync, statSync, writeFileSync } from 'node:fs';
import { basename, extname, join } from 'node:path';
import { createAumotion } from '../web/src/pipeline.js';
import { trackFile } from '../web/src/node/trackFile.js';

const USAGE = `usage: aumotion track <image|video>... [-o out.json | -o dir/]
  Tracks 68 landmarks, head pose and 24 action units in every frame (videos are decoded with ffmpeg).
  One input: JSON to -o FILE (or stdout). Several inputs: -o DIR/ gets DIR/<basename>.json each.`;

function parseArgs(argv) {
  const [command, ...rest] = argv;
  const inputs = [];
  let out = null;
  for (let i = 0; i < rest.length; i++) {
    if (rest[i] === '-o' || rest[i] === '--out') out = rest[++i];
    else if (rest[i] === '-h' || rest[i] === '--help') return { help: true };
    else inputs.push(rest[i]);
  }
  return { command, inputs, out };
}

function isDirTarget(out, count) {
  if (!out) return false;
  if (out.endsWith('/')) return true;
  try {
    return statSync(out).isDirectory();
  } catch {
    return count > 1;
  }
}

function progressBar(name) {
  if (!process.stderr.isTTY) return undefined;
  let last = 0;
  return (done, total) => {
    const now = Date.now();
    if (now - last < 100 && done !== total) return;
    last = now;
    const frac = total ? Math.min(1, done / total) : 0;
    const bar = '#'.repeat(Math.round(frac * 30)).padEnd(30, '.');
    process.stderr.write(`\r${name} [${bar}] ${done}/${total || '?'}`);
    if (done === total) process.stderr.write('\n');
  };
}

async function track(inputs, out) {
  if (!inputs.length) throw new UsageError('track needs at least one input file');
  const toDir = isDirTarget(out, inputs.length);
  if (inputs.length > 1 && !toDir) throw new UsageError('several inputs need -o DIR/');
  if (toDir) mkdirSync(out, { recursive: true });
  const pipeline = await createAumotion({ au: { threads: 1 } });
  let failed = 0;
  for (const input of inputs) {
    try {
      const doc = await trackFile(pipeline, input, { onProgress: progressBar(basename(input)) });
      const json = JSON.stringify(doc);
      if (toDir) writeFileSync(join(out, `${basename(input, extname(input))}.json`), json);
      else if (out) writeFileSync(out, json);
      else process.stdout.write(json + '\n');
    } catch (err) {
      failed++;
      process.stderr.write(`aumotion: ${err.message}\n`);
    }
  }
  await pipeline.dispose();
  return failed ? 1 : 0;
}

class UsageError extends Error {}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  if (args.help || !args.command) {
    process.stdout.write(USAGE + '\n');
    return args.help ? 0 : 2;
  }
  if (args.command === 'track') return track(args.inputs, args.out);
  throw new UsageError(`unknown command "${args.command}"`);
}

main().then((code) => { process.exitCode = code; }, (err) => {
  process.stderr.write(`aumotion: ${err.message}\n${err instanceof UsageError ? USAGE + '\n' : ''}`);
  process.exitCode = err instanceof UsageError ? 2 : 1;
});
