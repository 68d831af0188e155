// Decoded video frames in the decoder's own 4:2:0 layout (faceTracker.js loadVideoFrame, the core's
// wasm/src/yuv_frame.cpp): the page's video export hands each WebCodecs frame to the core as I420 or NV12
// bytes instead of asking the browser for RGBA (~10x dearer in Chromium). Checked here in Node with frames
// made to measure (objects with VideoFrame's format, colorSpace, allocationSize and copyTo); the real
// decoder's frames against its own RGBA copy: tests/pixel-reader.test.js (Chromium).
//   - every layout, matrix and range against the standards' float formulas (within 1 level), at odd sizes;
//   - the SIMD columns give the scalar columns' bytes exactly; NV12 gives I420's bytes;
//   - a face tracked from the loaded frame gets the landmarks of its RGBA bytes;
//   - what the core does not convert is refused (false) and leaves the loaded frame as it was; bad calls
//     into the C API fail with a reason.
// Always runs: no ../shared and no tools needed.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { faceFrames } from './helpers/fixtures.js';
import { createFaceTracker } from '../web/src/faceTracker.js';
import { readCString } from '../web/src/core.js';

const tracker = await createFaceTracker();
const core = tracker._core;

// The standards' Kr, Kb (BT.601, BT.709) and ranges: the oracle the fixed-point conversion is checked against.
const KR_KB = { smpte170m: [0.299, 0.114], bt470bg: [0.299, 0.114], bt709: [0.2126, 0.0722] };

function expectedRgb(Y, U, V, matrix, fullRange) {
  const [kr, kb] = KR_KB[matrix], kg = 1 - kr - kb;
  const y = fullRange ? Y : (Y - 16) * 255 / 219, s = fullRange ? 1 : 255 / 224, u = (U - 128) * s, v = (V - 128) * s;
  const clamp = (x) => Math.min(255, Math.max(0, x));
  return [clamp(y + 2 * (1 - kr) * v), clamp(y - 2 * (1 - kb) * kb / kg * u - 2 * (1 - kr) * kr / kg * v), clamp(y + 2 * (1 - kb) * u)];
}

/** Random planes of a w x h 4:2:0 frame: { y, u, v } (chroma (w+1)/2 x (h+1)/2). */
function randomPlanes(w, h, seed) {
  let s = seed >>> 0;
  const next = () => { s = (Math.imul(s, 1664525) + 1013904223) >>> 0; return s >>> 24; };
  const cw = (w + 1) >> 1, ch = (h + 1) >> 1;
  const fill = (n) => Uint8Array.from({ length: n }, next);
  return { w, h, cw, ch, y: fill(w * h), u: fill(cw * ch), v: fill(cw * ch) };
}

/** The planes as a VideoFrame-like object of `format` (I420 or NV12): copyTo honours its `layout`. */
function frameOf(planes, { format = 'I420', matrix = 'bt709', fullRange = false, ...extra } = {}) {
  const { w, h, cw, ch } = planes;
  const packed = (layout) => {
    const out = new Uint8Array(layout.at(-1).offset + (format === 'NV12' ? 2 * cw : cw) * ch);
    for (let r = 0; r < h; r++) out.set(planes.y.subarray(r * w, r * w + w), layout[0].offset + r * layout[0].stride);
    for (let r = 0; r < ch; r++) {
      for (let c = 0; c < cw; c++) {
        if (format === 'NV12') {
          out[layout[1].offset + r * layout[1].stride + 2 * c] = planes.u[r * cw + c];
          out[layout[1].offset + r * layout[1].stride + 2 * c + 1] = planes.v[r * cw + c];
        } else {
          out[layout[1].offset + r * layout[1].stride + c] = planes.u[r * cw + c];
          out[layout[2].offset + r * layout[2].stride + c] = planes.v[r * cw + c];
        }
      }
    }
    return out;
  };
  return {
    format, codedWidth: w, codedHeight: h, visibleRect: { x: 0, y: 0, width: w, height: h },
    colorSpace: { matrix, fullRange, primaries: matrix, transfer: matrix },
    allocationSize({ layout }) { return packed(layout).length; },
    async copyTo(dest, { layout }) { dest.set(packed(layout)); return layout; },
    ...extra,
  };
}

async function loaded(frame, w, h) {
  assert.equal(await tracker.loadVideoFrame(frame, w, h), true, `${frame.format} ${frame.colorSpace.matrix} loads`);
  return tracker.loadedRgba(w, h).slice();
}

test('loadVideoFrame: I420 and NV12, BT.601 and BT.709, limited and full range: within 1 level of the standard, any size', async () => {
  for (const [w, h] of [[1, 1], [7, 5], [15, 3], [64, 48], [101, 37]]) {
    const planes = randomPlanes(w, h, w * 1000 + h);
    for (const matrix of ['smpte170m', 'bt470bg', 'bt709']) {
      for (const fullRange of [false, true]) {
        const rgba = await loaded(frameOf(planes, { matrix, fullRange }), w, h);
        let worst = 0;
        for (let r = 0; r < h; r++) {
          for (let c = 0; c < w; c++) {
            const k = (r >> 1) * planes.cw + (c >> 1), want = expectedRgb(planes.y[r * w + c], planes.u[k], planes.v[k], matrix, fullRange);
            for (let i = 0; i < 3; i++) worst = Math.max(worst, Math.abs(rgba[4 * (r * w + c) + i] - want[i]));
            assert.equal(rgba[4 * (r * w + c) + 3], 255);
          }
        }
        assert.ok(worst <= 1, `${w}x${h} ${matrix} ${fullRange ? 'full' : 'limited'}: off by ${worst} levels`);
        assert.deepEqual(await loaded(frameOf(planes, { format: 'NV12', matrix, fullRange }), w, h), rgba, `${w}x${h} ${matrix}: NV12 = I420`);
      }
    }
  }
});

test('loadVideoFrame: the SIMD columns (8 at a time) give exactly the scalar columns\' bytes', async () => {
  // A 15-pixel-wide frame converts columns 0-7 with SIMD and 8-14 one by one; a 7-pixel-wide one with
  // the same first 7 columns (and chroma) converts them all one by one.
  const wide = randomPlanes(15, 9, 7), narrow = randomPlanes(7, 9, 8);
  for (let r = 0; r < 9; r++) narrow.y.set(wide.y.subarray(r * 15, r * 15 + 7), r * 7);
  for (let r = 0; r < wide.ch; r++) {
    narrow.u.set(wide.u.subarray(r * wide.cw, r * wide.cw + narrow.cw), r * narrow.cw);
    narrow.v.set(wide.v.subarray(r * wide.cw, r * wide.cw + narrow.cw), r * narrow.cw);
  }
  for (const format of ['I420', 'NV12']) {
    const a = await loaded(frameOf(wide, { format }), 15, 9), b = await loaded(frameOf(narrow, { format }), 7, 9);
    for (let r = 0; r < 9; r++) assert.deepEqual(a.subarray(r * 60, r * 60 + 28), b.subarray(r * 28, r * 28 + 28), `${format} row ${r}`);
  }
});

/** An RGBA frame as BT.601 limited-range I420 planes (the chroma of each 2x2 block's mean colour). */
function toPlanes(rgba, w, h) {
  const planes = { w, h, cw: (w + 1) >> 1, ch: (h + 1) >> 1 };
  planes.y = new Uint8Array(w * h);
  planes.u = new Uint8Array(planes.cw * planes.ch);
  planes.v = new Uint8Array(planes.cw * planes.ch);
  for (let i = 0; i < w * h; i++) planes.y[i] = Math.round(16 + (0.299 * rgba[4 * i] + 0.587 * rgba[4 * i + 1] + 0.114 * rgba[4 * i + 2]) * 219 / 255);
  for (let r = 0; r < planes.ch; r++) {
    for (let c = 0; c < planes.cw; c++) {
      let R = 0, G = 0, B = 0, n = 0;
      for (const [dy, dx] of [[0, 0], [0, 1], [1, 0], [1, 1]]) {
        const y = 2 * r + dy, x = 2 * c + dx;
        if (y < h && x < w) { R += rgba[4 * (y * w + x)]; G += rgba[4 * (y * w + x) + 1]; B += rgba[4 * (y * w + x) + 2]; n++; }
      }
      R /= n; G /= n; B /= n;
      const luma = 0.299 * R + 0.587 * G + 0.114 * B;
      planes.u[r * planes.cw + c] = Math.round(128 + (B - luma) / 1.772 * 224 / 255);
      planes.v[r * planes.cw + c] = Math.round(128 + (R - luma) / 1.402 * 224 / 255);
    }
  }
  return planes;
}

test('loadVideoFrame: a face tracked from the loaded frame (converted only where read) gets the landmarks and crops of its own RGBA bytes, and landmarks near the original\'s', async () => {
  const w = 640, h = 480, frames = faceFrames(6);
  const fromYuv = [], fromRgba = [], original = [];
  tracker.reset();
  for (const f of frames) {
    assert.equal(await tracker.loadVideoFrame(frameOf(toPlanes(f, w, h), { matrix: 'smpte170m' }), w, h), true);
    // (converted lazily: only the region around the face while it is tracked, and what the crop reads)
    const fr = tracker.process(null, w, h);
    assert.ok(fr.face, 'the face is found in the loaded frame');
    fromYuv.push([Array.from(fr.landmarks), Array.from(tracker.crop(96))]);
  }
  tracker.reset();
  for (const f of frames) {
    await tracker.loadVideoFrame(frameOf(toPlanes(f, w, h), { matrix: 'smpte170m' }), w, h);
    const fr = tracker.process(tracker.loadedRgba(w, h), w, h); // (the whole frame converted, then uploaded)
    fromRgba.push([Array.from(fr.landmarks), Array.from(tracker.crop(96))]);
  }
  tracker.reset();
  for (const f of frames) original.push(Array.from(tracker.process(f, w, h).landmarks));
  assert.deepEqual(fromYuv, fromRgba, 'null pixels = the loaded frame, byte for byte: the same landmarks and AU crops');
  const worst = Math.max(...fromYuv.flatMap(([lm], i) => lm.map((v, k) => Math.abs(v - original[i][k]))));
  assert.ok(worst < 2, `landmarks within ${worst.toFixed(2)} px of the RGBA original's (4:2:0 chroma, rounding)`);
});

test('loadVideoFrame refuses what the core does not convert (false) and a frame size out of range (BAD_ARGUMENT), and the loaded frame stays', async () => {
  const planes = randomPlanes(16, 8, 3), good = await loaded(frameOf(planes), 16, 8);
  const refused = [
    ['another pixel format', frameOf(planes, { format: 'RGBX' })],
    ['another matrix', frameOf(planes, { matrix: 'bt2020-ncl' })],
    ['no colour space', frameOf(planes, { colorSpace: {} })],
    ['a rotated frame', frameOf(planes, { rotation: 90 })],
    ['a flipped frame', frameOf(planes, { flip: true })],
    ['another visible size', frameOf(planes, { visibleRect: { x: 0, y: 0, width: 8, height: 8 } })],
    ['a frame without copyTo', { ...frameOf(planes), copyTo: undefined }],
    ['a copy of another size', { ...frameOf(planes), allocationSize: () => 99 }],
    ['not a frame', null],
  ];
  for (const [what, frame] of refused) {
    assert.equal(await tracker.loadVideoFrame(frame, 16, 8), false, what);
    assert.deepEqual(tracker.loadedRgba(16, 8), good, `${what}: the loaded frame is unchanged`);
  }
  assert.throws(() => tracker.process(null, 32, 8), (e) => e.code === 'BAD_ARGUMENT' && /no 32x8 frame is loaded/.test(e.message));
  const huge = randomPlanes(9000, 2, 5);
  await assert.rejects(tracker.loadVideoFrame(frameOf(huge), 9000, 2), (e) => e.code === 'BAD_ARGUMENT' && /^frame size 9000x2 is not between 1x1 and 8192x8192$/.test(e.message));
  await assert.rejects(tracker.loadVideoFrame(frameOf(planes), 16.5, 8), (e) => e.code === 'BAD_ARGUMENT' && /frame size 16.5x8/.test(e.message));
  assert.deepEqual(tracker.loadedRgba(16, 8), good, 'a frame size out of range: an error, and the loaded frame is unchanged');
});

test('the C API: au_tracker_load_yuv without a buffer of that size, or with unknown codes, fails with its reason', () => {
  const t = core._au_tracker_create();
  try {
    const reason = () => readCString(core, core._au_tracker_error(t));
    assert.ok(core._au_tracker_load_yuv(t, 8, 8, 1, 1, 0) < 0);
    assert.match(reason(), /YUV frame needs 96 bytes, but the YUV buffer holds 0/);
    assert.ok(core._au_tracker_yuv_buffer(t, 8, 8));
    assert.ok(core._au_tracker_load_yuv(t, 8, 8, 3, 1, 0) < 0);
    assert.match(reason(), /unknown YUV layout 3 or matrix 1/);
    assert.ok(core._au_tracker_load_yuv(t, 8, 8, 1, 9, 0) < 0);
    assert.match(reason(), /unknown YUV layout 1 or matrix 9/);
    assert.ok(core._au_tracker_load_yuv(t, 0, 8, 1, 1, 0) < 0);
    assert.match(reason(), /frame size 0x8/);
    assert.equal(core._au_tracker_yuv_buffer(t, 9000, 8), 0);
    assert.match(reason(), /frame size 9000x8/);
    assert.equal(core._au_tracker_load_yuv(t, 8, 8, 2, 2, 1), 0, 'a good call afterwards works');
  } finally {
    core._au_tracker_destroy(t);
  }
});

// The plane layout is the core's (yuv_frame.hpp yuvPlanes): what its converter reads, and what loadVideoFrame
// hands VideoFrame.copyTo. A 5x3 frame: chroma 3x2 (odd sides round up).
test('the C API: au_yuv_planes reports the tight I420 and NV12 layouts, and refuses unknown layouts and sizes', () => {
  const ptr = core._malloc(7 * 4);
  try {
    const planes = (layout, w, h) => {
      const n = core._au_yuv_planes(layout, w, h, ptr);
      return n < 0 ? n : { n, out: Array.from(new Int32Array(core.HEAPU8.buffer, ptr, 7)) };
    };
    assert.deepEqual(planes(1, 5, 3), { n: 3, out: [0, 5, 15, 3, 21, 3, 27] }, 'I420: Y, U, V, bytes');
    assert.deepEqual(planes(2, 5, 3), { n: 2, out: [0, 5, 15, 6, 0, 0, 27] }, 'NV12: Y, UV, bytes');
    assert.ok(planes(3, 5, 3) < 0, 'unknown layout');
    assert.ok(planes(1, 0, 3) < 0 && planes(1, 9000, 3) < 0, 'frame size out of range');
    assert.ok(core._au_yuv_planes(1, 5, 3, 0) < 0, 'no output');
  } finally {
    core._free(ptr);
  }
});
