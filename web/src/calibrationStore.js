// Where a user's AuCalibration (neutral baseline and gains) is remembered between visits: the
// page's localStorage, as JSON. Failure-tolerant both ways: storage that is blocked (sandboxed
// iframe, privacy settings), full, or holds something unreadable gives a fresh calibration on load
// and is skipped on save (the calibration still applies for the session).
//
//   const calibration = loadCalibration();
//   calibration.setGain('AU12', 1.5);
//   saveCalibration(calibration);
import { AuCalibration } from './auCalibration.js';

/** The localStorage key. */
export const CALIBRATION_KEY = 'aumotion.calibration';

/**
 * The saved calibration, or a new one where none is saved or it cannot be read.
 * @param {string} [key]
 * @returns {AuCalibration}
 */
export function loadCalibration(key = CALIBRATION_KEY) {
  try {
    return AuCalibration.fromJSON(JSON.parse(globalThis.localStorage?.getItem(key) ?? 'null'));
  } catch {
    return new AuCalibration();
  }
}

/**
 * Saves `calibration`; returns whether it was stored.
 * @param {AuCalibration} calibration
 * @param {string} [key]
 * @returns {boolean}
 */
export function saveCalibration(calibration, key = CALIBRATION_KEY) {
  try {
    const storage = globalThis.localStorage;
    storage?.setItem(key, JSON.stringify(calibration));
    return Boolean(storage);
  } catch {
    return false; // storage full or blocked (private mode)
  }
}
