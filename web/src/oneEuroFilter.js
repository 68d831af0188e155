// The 1€ filter (Casiez, Roussel, Vogel, CHI 2012) over N channels at once, in typed arrays.
//
// Why our own and not the `1eurofilter` package: that package ships CommonJS only, which a plain
// `<script type="module">` page cannot import, and it costs one object per channel. This is the same
// algorithm, step for step (tests/au-filter.test.js checks it against the package's output).
//
//   const f = new OneEuroFilter(24, { minCutoff: 0.2, beta: 4 });
//   const smooth = f.filter(values, timeSeconds);   // Float32Array(24), reused
import { AumotionError } from './aumotionError.js';

const TWO_PI = 2 * Math.PI;

/** Smoothing factor of a first-order low-pass at `cutoff` Hz for a sampling rate `freq` Hz. */
function alpha(cutoff, freq) {
  const tau = 1 / (TWO_PI * cutoff);
  return 1 / (1 + tau * freq);
}

export class OneEuroFilter {
  /**
   * @param {number} channels
   * @param {{ minCutoff?: number, beta?: number, dCutoff?: number, fps?: number }} [opts]
   *   minCutoff (Hz): lower removes more jitter at rest; beta: higher lags less on fast moves;
   *   dCutoff (Hz): cutoff of the speed estimate; fps: rate assumed until timestamps say otherwise.
   */
  constructor(channels, { minCutoff = 1, beta = 0, dCutoff = 1, fps = 30 } = {}) {
    if (!(minCutoff > 0) || !(dCutoff > 0) || !(fps > 0) || !(beta >= 0)) throw new AumotionError('BAD_OPTION', '1€ filter needs minCutoff, dCutoff, fps > 0 and beta >= 0');
    this.minCutoff = minCutoff;
    this.beta = beta;
    this.dCutoff = dCutoff;
    this._fps = fps;
    this._x = new Float64Array(channels);
    this._dx = new Float64Array(channels);
    this.out = new Float32Array(channels);
    this.reset();
  }

  /** Forget the history: the next value passes through unchanged. */
  reset() {
    this._freq = this._fps;
    this._lastTime = undefined;
    this._primed = false;
  }

  /** Filters `values` (array-like, one per channel) observed at `timeSec`; returns this.out. */
  filter(values, timeSec) {
    if (this._lastTime !== undefined && timeSec !== undefined && timeSec > this._lastTime) this._freq = 1 / (timeSec - this._lastTime);
    this._lastTime = timeSec;
    const n = this._x.length, x = this._x, dx = this._dx, out = this.out;
    if (!this._primed) {
      for (let k = 0; k < n; k++) { x[k] = values[k]; dx[k] = 0; out[k] = values[k]; }
      this._primed = true;
      return out;
    }
    const freq = this._freq, aD = alpha(this.dCutoff, freq);
    for (let k = 0; k < n; k++) {
      const v = values[k];
      const d = aD * ((v - x[k]) * freq) + (1 - aD) * dx[k];
      dx[k] = d;
      const a = alpha(this.minCutoff + this.beta * Math.abs(d), freq);
      x[k] = a * v + (1 - a) * x[k];
      out[k] = x[k];
    }
    return out;
  }
}
