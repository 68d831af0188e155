// Tracks many files in parallel: a pool of `node:worker_threads` workers, each with its own
// pipeline, takes the next input as it finishes one. Every input is tracked from a reset pipeline,
// so the result does not depend on the number of jobs or on which worker took the file.
//
//   await trackFiles(paths, { jobs: 4, csv: true, onDone: (i, r) => ..., onProgress: (i, done, total) => ... });
//   // r: { json, csv? (strings), frames, framesWithFace } or { error: { code, message } } (toErrorData)
import { Worker, isMainThread, parentPort, workerData } from 'node:worker_threads';
import { createAumotion } from '../pipeline.js';
import { trackToCsv, trackToJson } from '../trackExport.js';
import { startInputWhile, trackFile } from './trackFile.js';
import { AumotionError, toErrorData } from '../aumotionError.js';

const PIPELINE_OPTIONS = { au: { threads: 1 } }; // one core per job

async function trackOne(pipeline, path, csv, onProgress, opened) {
  try {
    const doc = await trackFile(pipeline, path, { onProgress, opened });
    return { json: trackToJson(doc), ...(csv ? { csv: trackToCsv(doc) } : {}), frames: doc.frames.length, framesWithFace: doc.summary.framesWithFace };
  } catch (err) {
    return { error: toErrorData(err) }; // crosses the worker_threads boundary by code
  }
}

async function trackSequential(inputs, { csv, onDone, onProgress }) {
  // The first input probed and decoding while the pipeline loads.
  const { opened: first, loaded: pipeline } = await startInputWhile(inputs[0], () => createAumotion(PIPELINE_OPTIONS));
  try {
    for (let i = 0; i < inputs.length; i++) onDone(i, await trackOne(pipeline, inputs[i], csv, (d, t) => onProgress?.(i, d, t), i === 0 ? first : undefined));
  } finally {
    await pipeline.dispose();
  }
}

/**
 * @param {string[]} inputs file paths
 * @param {{ jobs?: number, csv?: boolean, onDone: (index: number, result: object) => void,
 *   onProgress?: (index: number, done: number, total: number) => void }} opts `jobs` <= 1 runs in this thread
 */
export async function trackFiles(inputs, { jobs = 1, csv = false, onDone, onProgress }) {
  jobs = Math.max(1, Math.min(jobs, inputs.length));
  if (jobs === 1) return trackSequential(inputs, { csv, onDone, onProgress });
  let next = 0;
  const workers = new Set();
  const startWorker = () => new Promise((resolve, reject) => {
    const worker = new Worker(new URL(import.meta.url), { workerData: { aumotionTrackWorker: true, csv } });
    workers.add(worker);
    let current = -1, ready = false;
    const feed = () => {
      if (next >= inputs.length) return worker.terminate();
      current = next++;
      worker.postMessage({ index: current, path: inputs[current] });
    };
    worker.on('message', (m) => {
      if (m.type === 'ready') {
        ready = true;
        feed();
      }
      else if (m.type === 'progress') onProgress?.(m.index, m.done, m.total);
      else if (m.type === 'done') {
        current = -1;
        onDone(m.index, m.result);
        feed();
      }
    });
    worker.on('error', (err) => {
      if (!ready) return reject(new AumotionError('WORKER', `a tracking worker failed to start: ${err.message}`));
      if (current >= 0) onDone(current, { error: { message: `${inputs[current]}: ${err.message}`, code: 'WORKER' } });
      current = -1;
      resolve(next < inputs.length ? startWorker() : undefined); // a fresh worker for the rest
    });
    worker.on('exit', () => {
      // An exit without an 'error' (e.g. out of memory) must not drop the input it was working on.
      if (current >= 0) onDone(current, { error: { message: `${inputs[current]}: the tracking worker stopped`, code: 'WORKER' } });
      current = -1;
      resolve();
    });
  });
  try {
    await Promise.all(Array.from({ length: jobs }, startWorker));
  } finally {
    for (const w of workers) w.terminate();
  }
}

async function workerMain() {
  const pipeline = await createAumotion(PIPELINE_OPTIONS);
  parentPort.on('message', async ({ index, path }) => {
    const onProgress = (done, total) => parentPort.postMessage({ type: 'progress', index, done, total });
    parentPort.postMessage({ type: 'done', index, result: await trackOne(pipeline, path, workerData.csv, onProgress) });
  });
  parentPort.postMessage({ type: 'ready' });
}

if (!isMainThread && workerData?.aumotionTrackWorker) workerMain();
