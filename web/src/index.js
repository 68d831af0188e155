// Public API of the aumotion package (browser and Node), documented in docs/API.md. The stages, in
// data-flow order: frame -> tracker (detector, SDM landmarks, EPnP pose) -> AU regressor ->
// filters/calibration -> avatar rig / exporters. `aumotion/element` registers <aumotion-avatar>
// (browser only). Everything else is internal: reachable by the subpaths in package.json only.
export { createAumotion, Aumotion } from './pipeline.js';
export { createAumotionWorker, AumotionWorker } from './aumotionWorkerClient.js';
export { createFaceTracker, FaceTracker, solveHeadPose } from './faceTracker.js';
export { copyFrame } from './aumotionFrame.js';
export { AU_NAMES, AU_COUNT } from './auNames.js';
export { DEFAULT_SMOOTHING } from './auFilter.js';
export { AuCalibration } from './auCalibration.js';
export { loadAvatar, AvatarRig } from './avatarRig.js';
export { exportAnimationGlb } from './animationExporter.js';
export { exportAnimationVrma } from './vrmaExporter.js';
export { DEFAULT_AVATAR_URL, MAX_AVATAR_BYTES } from './avatarBinding.js';
export { trackDocument, trackToJson, trackToCsv, parseTrackDocument } from './trackExport.js';
export { toTrackFrame, TRACK_SCHEMA_VERSION } from './trackSchema.js';
export { AumotionError, ERROR_CODES } from './aumotionError.js';

// Types (TypeScript: `import type { AumotionFrame } from 'aumotion'`).
/** @typedef {import('./aumotionFrame.js').AumotionFrame} AumotionFrame */
/** @typedef {import('./aumotionFrame.js').HeadPose} HeadPose */
/** @typedef {import('./pipeline.js').AumotionOptions} AumotionOptions */
/** @typedef {import('./faceTracker.js').FaceTrackerOptions} FaceTrackerOptions */
/** @typedef {import('./faceTracker.js').TrackerOptions} TrackerOptions */
/** @typedef {import('./auRegressor.js').AuRegressorOptions} AuRegressorOptions */
/** @typedef {import('./trackSchema.js').TrackFrame} TrackFrame */
/** @typedef {import('./avatarBinding.js').AvatarSource} AvatarSource */
/** @typedef {import('./aumotionWorkerClient.js').VideoResult} VideoResult */
/** @typedef {import('./aumotionAvatarElement.js').AumotionFrameDetail} AumotionFrameDetail */
/** @typedef {keyof typeof import('./aumotionError.js').ERROR_CODES} ErrorCode */
