// What the avatar does while the tracker has no face: it holds the last pose for GAP_HOLD_MS, then
// eases back to neutral (AUs -> 0, head rotation -> identity) over GAP_EASE_MS with a smoothstep.
// Frames before the first face are neutral. AUs and head rotation are gap-filled separately (a frame
// with a face but no solved pose keeps its AUs and eases only the rotation). Pure functions: the glTF
// exporter and the page's playback use the same curve.
//
//   const { aus, quaternions, noFace } = fillFaceGaps(doc.frames, { fps: doc.source.fps });
import { AU_COUNT } from './auNames.js';
import { MIRRORED_AU } from './avatarMorphNames.js';

/** Milliseconds the last pose is held after the face is lost. */
export const GAP_HOLD_MS = 250;
/** Milliseconds of the ease back to neutral that follows the hold. */
export const GAP_EASE_MS = 500;

/** Weight of the last pose `t` ms after the face was lost: 1 during the hold, smoothstep down to 0. */
export function gapWeight(t, hold = GAP_HOLD_MS, ease = GAP_EASE_MS) {
  if (t <= hold) return 1;
  if (ease <= 0 || t >= hold + ease) return 0;
  const u = (t - hold) / ease;
  return 1 - u * u * (3 - 2 * u);
}

/** slerp(identity, q, w) into `out` ([x, y, z, w]); `q` unit. */
export function scaleRotation(q, w, out = new Float32Array(4)) {
  const [x, y, z, qw] = q;
  const s = qw < 0 ? -1 : 1; // shortest arc
  const half = Math.acos(Math.min(1, Math.abs(qw)));
  if (half < 1e-6) return setQ(out, 0, 0, 0, 1);
  const k = Math.sin(w * half) / Math.sin(half);
  return setQ(out, s * k * x, s * k * y, s * k * z, Math.cos(w * half));
}

/** The rotation as seen in a mirror (x -> -x): yaw and roll change sign, pitch stays. */
export function mirrorQuaternion(q, out = new Float32Array(4)) {
  return setQ(out, q[0], -q[1], -q[2], q[3]);
}

function setQ(out, x, y, z, w) {
  const n = Math.hypot(x, y, z, w) || 1;
  out[0] = x / n; out[1] = y / n; out[2] = z / n; out[3] = w / n;
  return out;
}

/** Frame times in ms: the track JSON's `time` (s) when strictly increasing, else index / fps. */
export function frameTimes(frames, fps) {
  const times = new Float64Array(frames.length);
  let ok = true;
  for (let i = 0; i < frames.length; i++) {
    times[i] = Number(frames[i]?.time) * 1000;
    if (!Number.isFinite(times[i]) || (i > 0 && !(times[i] > times[i - 1]))) ok = false;
  }
  if (ok) return times;
  const rate = fps > 0 ? fps : 30;
  return times.map((_, i) => (i * 1000) / rate);
}

/**
 * Per-frame AUs and head rotation with face gaps filled.
 * @param {Array<{ time?: number, face: boolean, aus?: number[]|null, pose?: { quaternion: number[] }|null }>} frames
 *   `aumotion track` frames (the file format: time in seconds)
 * @param {{ fps?: number, hold?: number, ease?: number, mirror?: boolean }} [opts] hold, ease: ms; `mirror`:
 *   swap Left/Right AUs and mirror the rotation (the avatar as the user's reflection)
 * @returns {{ times: Float64Array, aus: Float32Array[], quaternions: Float32Array[], noFace: boolean[] }} times in ms
 */
export function fillFaceGaps(frames, { fps = 0, hold = GAP_HOLD_MS, ease = GAP_EASE_MS, mirror = false } = {}) {
  const times = frameTimes(frames, fps);
  const filler = new FaceGapFiller({ hold, ease, mirror });
  const aus = [], quaternions = [], noFace = [];
  frames.forEach((f, i) => {
    const out = filler.next(times[i], f?.face ? f.aus : null, f?.face ? f.pose?.quaternion : null);
    aus.push(Float32Array.from(out.aus));
    quaternions.push(Float32Array.from(out.quaternion));
    noFace.push(!f?.face);
  });
  return { times, aus, quaternions, noFace };
}

/** The same curve one frame at a time (live playback). `next()` returns reused arrays. */
export class FaceGapFiller {
  /** @param {{ hold?: number, ease?: number, mirror?: boolean }} [opts] hold, ease: ms */
  constructor({ hold = GAP_HOLD_MS, ease = GAP_EASE_MS, mirror = false } = {}) {
    Object.assign(this, { hold, ease, mirror });
    this.aus = new Float32Array(AU_COUNT);
    this.quaternion = new Float32Array([0, 0, 0, 1]);
    this._lastAus = new Float32Array(AU_COUNT);
    this._lastQ = new Float32Array([0, 0, 0, 1]);
    this.reset();
  }

  /** Forgets the last pose (a new video): the next gap starts neutral. */
  reset() {
    this._ausLostAt = -Infinity; // time the AUs were last seen (-Infinity: never)
    this._poseLostAt = -Infinity;
  }

  /** `timeMs`: ms; `aus`: 24 values or null; `quaternion`: [x,y,z,w] or null. */
  next(timeMs, aus, quaternion) {
    if (aus) {
      for (let k = 0; k < AU_COUNT; k++) this._lastAus[k] = aus[this.mirror ? MIRRORED_AU[k] : k];
      this._ausLostAt = timeMs;
      this.aus.set(this._lastAus);
    } else {
      const w = gapWeight(timeMs - this._ausLostAt, this.hold, this.ease);
      for (let k = 0; k < AU_COUNT; k++) this.aus[k] = this._lastAus[k] * w;
    }
    if (quaternion) {
      if (this.mirror) mirrorQuaternion(quaternion, this._lastQ);
      else setQ(this._lastQ, quaternion[0], quaternion[1], quaternion[2], quaternion[3]);
      this._poseLostAt = timeMs;
      this.quaternion.set(this._lastQ);
    } else {
      scaleRotation(this._lastQ, gapWeight(timeMs - this._poseLostAt, this.hold, this.ease), this.quaternion);
    }
    return { aus: this.aus, quaternion: this.quaternion };
  }
}
