// Temporal smoothing of the AU vector: a 1€ filter (Casiez et al. 2012) on each AU. It removes frame-to-frame jitter on still faces and adapts its cutoff to the
// speed of change, so fast expressions (a blink) keep their timing.
import { OneEuroFilter } from './oneEuroFilter.js';
import { AU_COUNT } from './auNames.js';

// Chosen on the validation clips (models/au24.stability.json): the lowest still-face jitter among the
// settings tried, with no loss of accuracy against the teacher.
export const DEFAULT_SMOOTHING = Object.freeze({ minCutoff: 0.2, beta: 4.0 });

export class AuSmoother {
  constructor({ minCutoff = DEFAULT_SMOOTHING.minCutoff, beta = DEFAULT_SMOOTHING.beta, fps = 30 } = {}) {
    this._filter = new OneEuroFilter(AU_COUNT, { minCutoff, beta, dCutoff: 1.0, fps });
    this.aus = new Float32Array(AU_COUNT);
    this._lastTime = null;
  }

  /** Filters `aus` observed at `timeMs` (ms, like every time in the API); returns this.aus (reused). */
  filter(aus, timeMs) {
    // The filter needs strictly increasing timestamps; a repeated or backwards time restarts it.
    if (this._lastTime !== null && !(timeMs > this._lastTime)) this.reset();
    this._lastTime = timeMs;
    const smooth = this._filter.filter(aus, timeMs / 1000); // the 1€ filter's cutoffs are in Hz
    for (let k = 0; k < AU_COUNT; k++) this.aus[k] = Math.min(1, Math.max(0, smooth[k]));
    return this.aus;
  }

  /** Forget the history (face lost, new video). */
  reset() {
    this._filter.reset();
    this._lastTime = null;
  }
}
