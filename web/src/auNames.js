// The 24 facial action units, in model output order. Left/Right = the subject's own side (ARKit).
export const AU_NAMES = Object.freeze([
  'eyeBlinkLeft', 'eyeBlinkRight', 'eyeWideLeft', 'eyeWideRight', 'browDownLeft', 'browDownRight',
  'browOuterUpLeft', 'browOuterUpRight', 'jawOpen', 'jawLeft', 'jawRight', 'mouthSmileLeft',
  'mouthSmileRight', 'mouthStretchLeft', 'mouthStretchRight', 'mouthRollUpper', 'mouthRollLower',
  'jawForward', 'mouthUpperUp', 'mouthLowerDown', 'mouthFrown', 'mouthPucker', 'cheekPuff', 'noseSneer',
]);
export const AU_COUNT = AU_NAMES.length;
