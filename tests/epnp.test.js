// EPnP head pose: synthetic projections of the 3D mean face, error growth with pixel noise, sign
// conventions, and agreement with opencv.js solvePnP(SOLVEPNP_EPNP) on the same points.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import { existsSync, mkdirSync } from 'node:fs';
import { join } from 'node:path';
import { loadCore } from '../web/src/core.js';
import { solveHeadPose } from '../web/src/faceTracker.js';
import { ROOT } from './helpers/fixtures.js';

const W = 640, H = 480, F = Math.max(W, H);

function rng(seed) {
  return () => ((seed = (seed * 1664525 + 1013904223) >>> 0) / 2 ** 32);
}
function gauss(r) {
  return Math.sqrt(-2 * Math.log(r() + 1e-12)) * Math.cos(2 * Math.PI * r());
}
// three.js-convention rotation R3 = Ry(yaw) Rx(-pitch) Rz(roll) (see wasm/src/epnp.hpp).
function rotation(yaw, pitch, roll) {
  const [cy, sy, cp, sp, cr, sr] = [Math.cos(yaw), Math.sin(yaw), Math.cos(-pitch), Math.sin(-pitch), Math.cos(roll), Math.sin(roll)];
  const Ry = [cy, 0, sy, 0, 1, 0, -sy, 0, cy], Rx = [1, 0, 0, 0, cp, -sp, 0, sp, cp], Rz = [cr, -sr, 0, sr, cr, 0, 0, 0, 1];
  return mul(mul(Ry, Rx), Rz);
}
function mul(A, B) {
  const C = new Array(9).fill(0);
  for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) for (let k = 0; k < 3; k++) C[3 * i + j] += A[3 * i + k] * B[3 * k + j];
  return C;
}
// Projects the object points with a three.js-frame pose (camera looks down -z, y up).
function project(obj, R, t, noise, r) {
  const pts = new Float32Array(136);
  for (let i = 0; i < 68; i++) {
    const [x, y, z] = [obj[3 * i], obj[3 * i + 1], obj[3 * i + 2]];
    const X = R[0] * x + R[1] * y + R[2] * z + t[0];
    const Y = R[3] * x + R[4] * y + R[5] * z + t[1];
    const Z = R[6] * x + R[7] * y + R[8] * z + t[2];
    pts[2 * i] = (W - 1) / 2 + F * X / -Z + noise * gauss(r);
    pts[2 * i + 1] = (H - 1) / 2 - F * Y / -Z + noise * gauss(r);
  }
  return pts;
}
function quatToMat([x, y, z, w]) {
  return [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)];
}
function angleBetween(A, B) {
  let tr = 0;
  for (let i = 0; i < 3; i++) for (let k = 0; k < 3; k++) tr += A[3 * k + i] * B[3 * k + i];
  return (Math.acos(Math.min(1, Math.max(-1, (tr - 1) / 2))) * 180) / Math.PI;
}

const core = await loadCore();
const meanFace = core.HEAPF32.slice(core._au_mean_face3d() >> 2, (core._au_mean_face3d() >> 2) + 204);

test('EPnP recovers synthetic poses; error grows gracefully with pixel noise', async () => {
  const r = rng(3);
  const table = [];
  for (const noise of [0, 1, 2, 4]) {
    const errs = [];
    for (let n = 0; n < 150; n++) {
      const R = rotation((r() - 0.5) * 1.4, (r() - 0.5) * 0.9, (r() - 0.5) * 0.8);
      const t = [(r() - 0.5) * 200, (r() - 0.5) * 150, -(450 + 400 * r())];
      const pose = await solveHeadPose(project(meanFace, R, t, noise, r), W, H);
      assert.ok(pose, 'solved');
      errs.push(angleBetween(quatToMat(pose.quaternion), R));
    }
    errs.sort((a, b) => a - b);
    table.push({ noise, median: errs[errs.length >> 1], p90: errs[Math.floor(errs.length * 0.9)] });
  }
  console.log('EPnP rotation error (deg) vs pixel noise:', JSON.stringify(table.map((e) => ({ ...e, median: +e.median.toFixed(3), p90: +e.p90.toFixed(3) }))));
  assert.ok(table[0].p90 < 0.01, 'exact without noise');
  assert.ok(table[2].median < 2.0, '2 px noise: median under 2 degrees');
  assert.ok(table[3].median < 4.0 && table[3].median > table[1].median, 'error grows with noise, stays bounded');
});

test('head pose signs follow the documented convention', async () => {
  const t = [0, 0, -600];
  const ypr = async (yaw, pitch, roll) => (await solveHeadPose(project(meanFace, rotation(yaw, pitch, roll), t, 0, rng(1)), W, H)).yawPitchRoll;
  const frontal = await ypr(0, 0, 0);
  assert.ok(Math.hypot(...frontal) < 0.01, `frontal ${frontal}`);
  const turned = await ypr(0.4, 0, 0);
  assert.ok(Math.abs(turned[0] - 22.92) < 0.05, `yaw ${turned}`);
  const up = await ypr(0, 0.3, 0);
  assert.ok(Math.abs(up[1] - 17.19) < 0.05, `pitch ${up}`);
  // Subject turning to their left moves the nose tip toward the viewer's right (+x in the image).
  const pts = project(meanFace, rotation(0.4, 0, 0), t, 0, rng(1));
  const ptsFront = project(meanFace, rotation(0, 0, 0), t, 0, rng(1));
  assert.ok(pts[60] > ptsFront[60] + 5, 'nose tip moves right in the image for yaw > 0');
});

test('agrees with opencv.js solvePnP (SOLVEPNP_EPNP) on the same points', async () => {
  const cv = await loadOpenCv();
  const r = rng(11);
  const diffs = [];
  for (let n = 0; n < 30; n++) {
    const R = rotation((r() - 0.5) * 1.2, (r() - 0.5) * 0.8, (r() - 0.5) * 0.6);
    const t = [(r() - 0.5) * 100, (r() - 0.5) * 100, -(500 + 300 * r())];
    const img = project(meanFace, R, t, 1.0, r);
    const ours = await solveHeadPose(img, W, H);
    // OpenCV camera: y down, z forward; our object frame is y up / z to the viewer, so convert the
    // image points only (the object points are the same) and compare rotations through C.
    const objMat = cv.matFromArray(68, 3, cv.CV_64F, Array.from(meanFace));
    const imgMat = cv.matFromArray(68, 2, cv.CV_64F, Array.from(img));
    const K = cv.matFromArray(3, 3, cv.CV_64F, [F, 0, (W - 1) / 2, 0, F, (H - 1) / 2, 0, 0, 1]);
    const dist = cv.Mat.zeros(4, 1, cv.CV_64F);
    const rvec = new cv.Mat(), tvec = new cv.Mat(), Rcv = new cv.Mat();
    assert.ok(cv.solvePnP(objMat, imgMat, K, dist, rvec, tvec, false, cv.SOLVEPNP_EPNP));
    cv.Rodrigues(rvec, Rcv);
    const Rc = Array.from(Rcv.data64F);
    const R3 = [Rc[0], Rc[1], Rc[2], -Rc[3], -Rc[4], -Rc[5], -Rc[6], -Rc[7], -Rc[8]]; // C * R
    diffs.push(angleBetween(quatToMat(ours.quaternion), R3));
    [objMat, imgMat, K, dist, rvec, tvec, Rcv].forEach((m) => m.delete());
  }
  diffs.sort((a, b) => a - b);
  const median = diffs[diffs.length >> 1];
  console.log(`ours vs opencv.js EPnP at 1 px noise: median ${median.toFixed(3)} deg, max ${diffs.at(-1).toFixed(3)} deg`);
  assert.ok(median < 1.0, `median difference ${median}`);
});

// @techstark/opencv-js 4.5 exports a thenable that resolves to itself: unwrap it once by hand
// (awaiting it directly would recurse forever).
async function loadOpenCv() {
  const mod = await import('@techstark/opencv-js');
  const cv = mod.default ?? mod;
  if (cv.Mat) return cv;
  return new Promise((resolve) => {
    cv.then((ready) => {
      delete ready.then;
      resolve(ready);
    });
  });
}

test('native EPnP unit test (wasm/tests/epnp_test.cpp)', { skip: spawnSync('g++', ['--version']).status === 0 ? false : 'needs g++' }, () => {
  const out = join(ROOT, 'build', 'native');
  if (!existsSync(out)) mkdirSync(out, { recursive: true });
  const exe = join(out, 'epnp_test');
  const b = spawnSync('g++', ['-O2', '-std=c++17', '-Iwasm/src', 'wasm/src/epnp.cpp', 'wasm/tests/epnp_test.cpp', '-o', exe], { cwd: ROOT, encoding: 'utf8' });
  assert.equal(b.status, 0, b.stderr);
  const r = spawnSync(exe, [], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stdout + r.stderr);
});
