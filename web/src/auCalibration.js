// Per-user neutral calibration and gain for the AU vector (the "filters/calibration" stage).
//
// Everyone's resting face differs (a mouth that turns down, heavy lids), so the model's output at
// rest is not 0 for everyone. The user holds a neutral face for about a second; the per-AU median
// becomes the baseline, and each AU is rescaled so the baseline maps to 0 and 1 stays 1:
//   out = clamp(gain * (a - b) / (1 - b), 0, 1)
import { AU_COUNT, AU_NAMES } from './auNames.js';
import { AumotionError } from './aumotionError.js';

export const CALIBRATION_VERSION = 1;

export class AuCalibration {
  /** @param {{ baseline?: ArrayLike<number>, gain?: ArrayLike<number> }} [init] 24 values each, AU_NAMES order */
  constructor({ baseline, gain } = {}) {
    this.baseline = Float32Array.from(baseline ?? new Array(AU_COUNT).fill(0));
    this.gain = Float32Array.from(gain ?? new Array(AU_COUNT).fill(1));
    if (this.baseline.length !== AU_COUNT || this.gain.length !== AU_COUNT) throw new AumotionError('BAD_ARGUMENT', `a calibration has ${AU_COUNT} baselines and gains`);
    this.out = new Float32Array(AU_COUNT);
    this._samples = null;
  }

  get calibrating() { return this._samples !== null; }

  /** Starts collecting neutral-face samples (call addSample per frame, then finish). */
  begin() { this._samples = []; }

  /** @param {ArrayLike<number>|null} aus */
  addSample(aus) {
    if (this._samples && aus) this._samples.push(Float32Array.from(aus));
  }

  /** Ends collection: the baseline becomes the per-AU median. Returns the sample count (0 = unchanged). */
  finish(minSamples = 5) {
    const samples = this._samples ?? [];
    this._samples = null;
    if (samples.length < minSamples) return 0;
    for (let k = 0; k < AU_COUNT; k++) {
      const v = samples.map((s) => s[k]).sort((a, b) => a - b);
      this.baseline[k] = Math.min(0.9, v[v.length >> 1]); // a baseline of 1 would leave no range
    }
    return samples.length;
  }

  /** @param {string} auId one of AU_NAMES @param {number} gain 0..10 */
  setGain(auId, gain) {
    const k = AU_NAMES.indexOf(auId);
    if (k < 0) throw new AumotionError('BAD_ARGUMENT', `unknown AU "${auId}"`);
    if (!(gain >= 0 && gain <= 10)) throw new AumotionError('BAD_ARGUMENT', 'an AU gain must be between 0 and 10');
    this.gain[k] = gain;
  }

  /**
   * Calibrated copy of `aus` (this.out, reused); null stays null.
   * @param {ArrayLike<number>|null} aus
   * @returns {Float32Array|null}
   */
  apply(aus) {
    if (!aus) return null;
    for (let k = 0; k < AU_COUNT; k++) {
      const b = this.baseline[k];
      const v = (this.gain[k] * (aus[k] - b)) / (1 - b);
      this.out[k] = v < 0 ? 0 : v > 1 ? 1 : v;
    }
    return this.out;
  }

  reset() {
    this.baseline.fill(0);
    this.gain.fill(1);
  }

  toJSON() {
    return { version: CALIBRATION_VERSION, auNames: AU_NAMES, baseline: Array.from(this.baseline, (v) => Math.round(v * 1e4) / 1e4), gain: Array.from(this.gain) };
  }

  /** From toJSON() output; anything else (another version, other AU ids) gives a neutral calibration. */
  static fromJSON(json) {
    const ok = json && json.version === CALIBRATION_VERSION && Array.isArray(json.auNames) && json.auNames.join() === AU_NAMES.join()
      && json.baseline?.length === AU_COUNT && json.gain?.length === AU_COUNT && [...json.baseline, ...json.gain].every(Number.isFinite);
    return ok ? new AuCalibration(json) : new AuCalibration();
  }
}
