// Public API of the aumotion package (browser and Node).
export { createAumotion, Aumotion, pipelineFrameToJSON } from './pipeline.js';
export { createFaceTracker, FaceTracker, solveHeadPose, frameToJSON } from './faceTracker.js';
export { createAuRegressor, AuRegressor, AU_INPUT_SIZE } from './auRegressor.js';
export { AU_NAMES, AU_COUNT } from './auNames.js';
