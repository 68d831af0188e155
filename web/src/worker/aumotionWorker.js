// Web Worker entry: the pipeline host behind AumotionWorker (web/src/aumotionWorkerClient.js).
import { createPipelineHost } from './pipelineHost.js';

const dispatch = createPipelineHost((message, transfer = []) => self.postMessage(message, transfer));
self.onmessage = ({ data }) => dispatch(data);
