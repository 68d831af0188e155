// Side-effect entry: `import 'aumotion/element'` registers <aumotion-avatar>.
import { defineAumotionAvatar } from './aumotionAvatarElement.js';

defineAumotionAvatar();
export { AumotionAvatarElement, defineAumotionAvatar } from './aumotionAvatarElement.js';
/** @typedef {import('./aumotionAvatarElement.js').AumotionFrameDetail} AumotionFrameDetail detail of the `frame` event */
