// The public surface: what `aumotion` exports, the one error type and its documented codes, the one
// frame shape. docs/API.md is the one place the API is documented: these tests keep it true.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { ROOT } from './helpers/fixtures.js';
import * as api from '../web/src/index.js';
import { AumotionError, ERROR_CODES, asAumotionError, fromErrorData, toErrorData } from '../web/src/aumotionError.js';
import { copyFrame, createFrame } from '../web/src/aumotionFrame.js';
import { toTrackFrame } from '../web/src/trackSchema.js';

const DOC = readFileSync(join(ROOT, 'docs', 'API.md'), 'utf8');

test('every root export is documented in docs/API.md, and nothing internal is exported', () => {
  const names = Object.keys(api).sort();
  const undocumented = names.filter((n) => !new RegExp(`\`${n}[\`(. ]`).test(DOC));
  assert.deepEqual(undocumented, [], 'root exports missing from docs/API.md');
  for (const internal of ['OneEuroFilter', 'FaceGapFiller', 'TrackRecording', 'openVideoFile', 'createAuRegressor', 'MediaError', 'AvatarError', 'pipelineFrameToJSON', 'frameToJSON', 'trackFrameJSON']) {
    assert.ok(!(internal in api), `${internal} is internal`);
  }
});

test('the error table in docs/API.md is ERROR_CODES, code for code and word for word', () => {
  const section = DOC.slice(DOC.indexOf('## Errors'), DOC.indexOf('## The element'));
  const rows = [...section.matchAll(/^\| `([A-Z_]+)` \| (.+) \|$/gm)].map((m) => [m[1], m[2]]);
  assert.deepEqual(rows, Object.entries(ERROR_CODES));
});

test('AumotionError: a known code, a message, a name; unknown codes are a bug; it crosses a worker by code', () => {
  const e = new AumotionError('NO_FACE', 'no face in any frame');
  assert.ok(e instanceof Error);
  assert.equal(e.name, 'AumotionError');
  assert.equal(e.code, 'NO_FACE');
  assert.throws(() => new AumotionError('OOPS', 'x'), /unknown error code OOPS/);
  const back = fromErrorData(structuredClone(toErrorData(e)));
  assert.ok(back instanceof AumotionError);
  assert.deepEqual([back.code, back.message], ['NO_FACE', 'no face in any frame']);
  // A foreign error becomes INTERNAL with its message; a forged code too.
  assert.deepEqual(toErrorData(new TypeError('boom')), { code: 'INTERNAL', message: 'boom' });
  assert.equal(fromErrorData({ code: 'NOPE', message: 'm' }).code, 'INTERNAL');
  const wrapped = asAumotionError(new RangeError('r'), 'DECODE');
  assert.deepEqual([wrapped.code, wrapped.message, wrapped.cause instanceof RangeError], ['DECODE', 'r', true]);
  assert.equal(asAumotionError(e), e);
});

test('one frame shape: createFrame, copyFrame (owns its arrays, clones across threads), toTrackFrame (the file format)', () => {
  const f = createFrame();
  assert.deepEqual(Object.keys(f), ['index', 'time', 'face', 'mode', 'confidence', 'box', 'landmarks', 'pose', 'aus', 'ms', 'width', 'height']);
  assert.equal(f.pose.ok, false);
  Object.assign(f, { index: 3, time: 1500, face: true, mode: 'tracked', confidence: 0.9, width: 640, height: 480 });
  f.box.set([10, 20, 100, 120]);
  f.landmarks.fill(50.123);
  f.pose.quaternion.set([0, 0.1, 0, 0.995]);
  f.pose.yawPitchRoll.set([11.234, -2, 0]);
  f.pose.translation.set([1, 2, -500]);
  f.pose.ok = true;
  f.aus = new Float32Array(24).fill(0.25);
  const c = copyFrame(f);
  assert.deepEqual(structuredClone(c), c);
  f.landmarks[0] = 0;
  f.aus[0] = 1;
  assert.equal(c.landmarks[0], Float32Array.of(50.123)[0], 'the copy owns its landmarks');
  assert.equal(c.aus[0], 0.25, 'and its AUs');
  const t = toTrackFrame(c);
  assert.deepEqual(Object.keys(t), ['index', 'time', 'face', 'confidence', 'box', 'landmarks', 'pose', 'aus']);
  assert.equal(t.time, 1.5, 'the file format is in seconds');
  assert.equal(t.landmarks.length, 68);
  assert.deepEqual(t.landmarks[0], [50.12, 50.12]);
  assert.deepEqual(t.pose.yawPitchRoll, [11.23, -2, 0]);
  assert.equal(t.aus.length, 24);
  c.pose.ok = false;
  assert.equal(toTrackFrame(c).pose, null, 'an unsolved pose is null in the file');
  c.face = false;
  assert.deepEqual(toTrackFrame(c), { index: 3, time: 1.5, face: false, confidence: 0.9, box: null, landmarks: null, pose: null, aus: null });
});
