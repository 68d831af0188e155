// The 24 facial action units, in model output order. Left/Right = the subject's own side (ARKit).
export const AU_NAMES = Object.freeze([
  'eyeBlinkLeft', 'eyeBlinkRight', 'eyeWideLeft', 'eyeWideRight', 'browDownLeft', 'browDownRight',
  'browOuterUpLeft', 'browOuterUpRight', 'jawOpen', 'jawLeft', 'jawRight', 'mouthSmileLeft',
  'mouthSmileRight', 'mouthStretchLeft', 'mouthStretchRight', 'mouthRollUpper', 'mouthRollLower',
  'jawForward', 'mouthUpperUp', 'mouthLowerDown', 'mouthFrown', 'mouthPucker', 'cheekPuff', 'noseSneer',
]);
export const AU_COUNT = AU_NAMES.length;

// Our unsided ids that ARKit splits into a Left and a Right shape (mouthUpperUpLeft + ...Right):
// an avatar's or a renderer's pair carries the AU together.
export const ARKIT_SPLIT_AUS = new Set(['mouthUpperUp', 'mouthLowerDown', 'mouthFrown', 'noseSneer']);

/** The ARKit shape names of one AU id: the id itself, or its Left and Right shapes. */
export const arkitShapesOf = (au) => (ARKIT_SPLIT_AUS.has(au) ? [au + 'Left', au + 'Right'] : [au]);
