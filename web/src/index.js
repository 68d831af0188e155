// Public API of the aumotion package (browser and Node). The stages, in data-flow order:
// frame -> tracker (detector, SDM landmarks, EPnP pose) -> AU regressor -> filters/calibration
// -> avatar rig / exporters. `aumotion/element` registers <aumotion-avatar> (browser only).
export { createAumotion, Aumotion, pipelineFrameToJSON } from './pipeline.js';
export { createAumotionWorker, AumotionWorker } from './aumotionWorkerClient.js';
export { createFaceTracker, FaceTracker, solveHeadPose, frameToJSON } from './faceTracker.js';
export { createAuRegressor, AuRegressor, AU_INPUT_SIZE } from './auRegressor.js';
export { AU_NAMES, AU_COUNT } from './auNames.js';
export { AuSmoother, DEFAULT_SMOOTHING } from './auFilter.js';
export { OneEuroFilter } from './oneEuroFilter.js';
export { AuCalibration } from './auCalibration.js';
export { FaceGapFiller, fillFaceGaps } from './faceGaps.js';
export { loadAvatar, AvatarRig } from './avatarRig.js';
export { AvatarError } from './avatarError.js';
export { resolveMorphTargets, canonicalMorphName, MIRRORED_AU } from './avatarMorphNames.js';
export { exportAnimationGlb } from './animationExporter.js';
export { trackDocument, trackToCsv, parseTrackDocument } from './trackExport.js';
export { trackFrameJSON, TRACK_SCHEMA_VERSION } from './trackSchema.js';
export { TrackRecording } from './trackRecording.js';
export { openVideoFile } from './videoFileSource.js';
export { MediaError } from './mediaError.js';

// Types (TypeScript: `import type { PipelineFrame } from 'aumotion'`).
/** @typedef {import('./pipeline.js').PipelineFrame} PipelineFrame */
/** @typedef {import('./pipeline.js').AumotionOptions} AumotionOptions */
/** @typedef {import('./faceTracker.js').TrackerFrame} TrackerFrame */
/** @typedef {import('./faceTracker.js').HeadPose} HeadPose */
/** @typedef {import('./faceTracker.js').FaceTrackerOptions} FaceTrackerOptions */
/** @typedef {import('./auRegressor.js').AuRegressorOptions} AuRegressorOptions */
/** @typedef {import('./trackSchema.js').TrackFrame} TrackFrame */
/** @typedef {import('./aumotionWorkerClient.js').WorkerFrame} WorkerFrame */
/** @typedef {import('./aumotionWorkerClient.js').VideoResult} VideoResult */
/** @typedef {import('./aumotionAvatarElement.js').AumotionFrameDetail} AumotionFrameDetail */
