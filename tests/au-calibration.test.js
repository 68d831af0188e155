// Neutral calibration: a user's resting AUs map to 0, full intensity stays 1, settings round-trip.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { AuCalibration } from '../web/src/auCalibration.js';
import { AU_NAMES } from '../web/src/auNames.js';

test('the neutral median becomes the baseline; 1 stays 1; gains scale', () => {
  const cal = new AuCalibration();
  cal.begin();
  for (let i = 0; i < 30; i++) cal.addSample(new Float32Array(24).fill(0.2 + (i % 3) * 0.01));
  cal.addSample(new Float32Array(24).fill(0.95)); // one outlier frame (a blink) does not move the median
  assert.equal(cal.finish(), 31);
  const out = cal.apply(new Float32Array(24).fill(0.2));
  assert.ok(out.every((v) => v < 0.02), 'resting face reads ~0');
  assert.ok(cal.apply(new Float32Array(24).fill(1)).every((v) => Math.abs(v - 1) < 1e-6), 'full intensity stays 1');
  cal.setGain('jawOpen', 2);
  const k = AU_NAMES.indexOf('jawOpen');
  assert.ok(Math.abs(cal.apply(new Float32Array(24).fill(0.5))[k] - 2 * (0.5 - cal.baseline[k]) / (1 - cal.baseline[k])) < 1e-6);
  assert.throws(() => cal.setGain('nope', 1), /unknown AU/);
  assert.equal(cal.apply(null), null);
});

test('too few samples leave the calibration unchanged; JSON round-trips; bad JSON is neutral', () => {
  const cal = new AuCalibration();
  cal.begin();
  cal.addSample(new Float32Array(24).fill(0.5));
  assert.equal(cal.finish(), 0);
  assert.ok(cal.baseline.every((v) => v === 0));
  cal.baseline[3] = 0.25;
  cal.gain[5] = 1.5;
  const back = AuCalibration.fromJSON(JSON.parse(JSON.stringify(cal)));
  assert.equal(back.baseline[3], 0.25);
  assert.equal(back.gain[5], 1.5);
  for (const bad of [null, {}, { version: 1, auNames: ['x'], baseline: [], gain: [] }, { ...cal.toJSON(), baseline: new Array(24).fill('a') }]) {
    assert.ok(AuCalibration.fromJSON(bad).baseline.every((v) => v === 0));
  }
});
