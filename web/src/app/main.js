// The page: <aumotion-avatar> (live camera or a dropped video) + camera view with landmarks, AU bars
// with per-AU gain, head angles, fps and per-stage ms; video -> animation with progress, playback
// in sync, AU timeline and downloads. Built only on the package's public API.
import { DEFAULT_AVATAR_URL, defineAumotionAvatar } from '../aumotionAvatarElement.js';
import { AU_NAMES } from '../auNames.js';
import { createAuBars } from './auBars.js';
import { createTimeline } from './timeline.js';

const $ = (id) => document.getElementById(id);
const avatar = $('avatar');
const camera = $('camera'), playback = $('playback'), overlay = $('overlay');
const ctx = overlay.getContext('2d');

function showError(message) {
  $('error').textContent = message;
  $('error').hidden = !message;
}
const status = (text) => { $('status').textContent = text; };

avatar.addEventListener('error', (e) => showError(e.detail.message));
avatar.addEventListener('avatarload', (e) => {
  const { missing } = e.detail;
  bars.markMissing(missing);
  $('avatar-info').textContent = avatar.rig?.warning // a VRM without expressions: the face cannot move
    ?? (missing.length ? `This avatar cannot show: ${missing.join(', ')}.` : 'This avatar shows all 24 action units.');
  // A VRM's animation downloads as a .vrma (VRM Animation); a glTF avatar's as the avatar .glb.
  const vrm = Boolean(avatar.rig?.vrm);
  $('dl-vrma').hidden = !vrm;
  $('dl-glb').hidden = $('dl-glb-meshopt').hidden = vrm;
});
defineAumotionAvatar(); // after the listeners: the element reports a missing WebGL as it connects
const bars = createAuBars($('au-bars'), AU_NAMES, {
  gain: (id) => avatar.calibration.gain[AU_NAMES.indexOf(id)],
  setGain: (id, g) => avatar.setGain(id, g),
});
avatar.ready.then(() => {
  const { inWorker, crossOriginIsolated, auThreads } = avatar.pipeline.info;
  status(`Ready (pipeline ${inWorker ? 'in a worker' : 'on the page thread'}, AU model on ${auThreads} thread${auThreads === 1 ? '' : 's'}${crossOriginIsolated ? ', page cross-origin isolated' : ''}).`);
}, () => status('Models failed to load.'));

// ---- live ---------------------------------------------------------------------------------------

let last = 0, fps = 0;
avatar.addEventListener('frame', (e) => {
  const f = e.detail;
  if (f.source !== 'camera') return; // a video's frames: its progress and playback show them
  const now = performance.now();
  if (last) fps = 0.9 * fps + 0.1 * (1000 / Math.max(1, now - last));
  last = now;
  $('fps').textContent = fps.toFixed(0);
  $('ms').textContent = `${f.ms.track.toFixed(1)} / ${f.ms.au.toFixed(1)} / ${avatar.lastApplyMs?.toFixed(2) ?? '–'}`;
  drawLandmarks(f);
  if (!f.face) return status('No face in view: the avatar holds, then returns to neutral.');
  status(`Face (${f.mode}, confidence ${f.confidence.toFixed(2)})${avatar.calibration.calibrating ? ' — calibrating, hold still…' : ''}`);
  if (f.pose.ok) $('angles').textContent = Array.from(f.pose.yawPitchRoll, (v) => `${v.toFixed(0)}°`).join(' / ');
  if (f.aus) bars.update(f.aus);
});

function drawLandmarks(f) {
  if (overlay.width !== f.width || overlay.height !== f.height) { overlay.width = f.width; overlay.height = f.height; }
  ctx.clearRect(0, 0, overlay.width, overlay.height);
  if (!f.face || !$('show-landmarks').checked) return;
  ctx.fillStyle = '#3cf06e';
  for (let i = 0; i < f.landmarks.length; i += 2) ctx.fillRect(f.landmarks[i] - 1.5, f.landmarks[i + 1] - 1.5, 3, 3);
}

$('start').addEventListener('click', async () => {
  showError('');
  try {
    await avatar.startCamera();
  } catch {
    return; // the element reported it (error event)
  }
  playback.hidden = true;
  camera.hidden = false;
  camera.srcObject = avatar.stream;
  camera.play();
  $('start').disabled = true;
  $('stop').disabled = false;
  $('calibrate').disabled = false;
  $('record').disabled = false;
});

$('stop').addEventListener('click', () => {
  avatar.stopCamera(); // a take being recorded ends and is kept (recordingstop)
  $('record').disabled = true;
  camera.srcObject = null;
  ctx.clearRect(0, 0, overlay.width, overlay.height);
  $('start').disabled = false;
  $('stop').disabled = true;
  $('calibrate').disabled = true;
  status('Camera stopped.');
});

// ---- live takes: Record / Stop while the camera runs; the take downloads like a video's result --

$('record').addEventListener('click', async () => {
  if (avatar.take) return void avatar.stopRecording().catch(() => {}); // showTake() runs on recordingstop
  showError('');
  try {
    await avatar.startRecording();
  } catch {
    return; // reported by the element
  }
  $('record').textContent = '■ Stop recording';
  $('record').classList.add('recording');
  status('Recording a take…');
});
avatar.addEventListener('recordingstop', (e) => {
  $('record').textContent = '● Record';
  $('record').classList.remove('recording');
  showTake(e.detail);
});

function showTake({ frames, seconds }) {
  const { curves, source } = avatar.recording;
  const faces = curves.face.reduce((a, b) => a + b, 0);
  $('result-text').textContent = `Take: ${frames} camera frames in ${seconds.toFixed(1)} s (${source.width}×${source.height}, ${source.fps.toFixed(1)} frames/s). Face in ${faces} frames${faces < frames ? `; ${frames - faces} without (marked grey: the avatar holds, then eases to neutral)` : ''}.`;
  $('result').hidden = false;
  timeline.show(curves);
  status(`Take recorded: ${frames} frames. Download it below.`);
}

$('calibrate').addEventListener('click', async () => {
  try {
    const n = await avatar.calibrateNeutral(1000);
    status(`Calibrated on ${n} frames (saved in this browser).`);
  } catch {
    // reported by the element
  }
});
$('uncalibrate').addEventListener('click', () => { avatar.resetCalibration(); bars.refreshGains(); status('Calibration reset.'); });

const applyMirror = () => {
  avatar.mirror = $('mirror').checked;
  $('stage').classList.toggle('mirrored', $('mirror').checked);
};
$('mirror').addEventListener('change', applyMirror);
applyMirror();
$('smoothing').addEventListener('change', () => avatar.setAttribute('smoothing', $('smoothing').value));

// ---- avatar picker ----------------------------------------------------------------------------

// Each input forgets its file once taken, so choosing the same file again (a second export of the same
// video, the same avatar after another) fires 'change' again.
function takeFile(input) {
  const file = input.files[0];
  input.value = '';
  return file;
}
$('avatar-pick').addEventListener('change', () => {
  if ($('avatar-pick').value === 'file') $('avatar-file').click();
  else avatar.setAvatar(DEFAULT_AVATAR_URL).catch(() => {});
});
$('avatar-file').addEventListener('change', () => loadAvatarFile(takeFile($('avatar-file'))));

async function loadAvatarFile(file) {
  if (!file) return;
  showError('');
  try {
    await avatar.setAvatar(file);
    status(`Avatar "${file.name}" loaded.`);
  } catch {
    $('avatar-pick').value = 'default'; // the previous avatar stays
  }
}

// ---- video -> animation -----------------------------------------------------------------------

const drop = $('drop');
let controller = null, videoUrl = null;
const timeline = createTimeline($('timeline'), $('curve-pick'), AU_NAMES);

drop.addEventListener('dragover', (e) => { e.preventDefault(); drop.classList.add('over'); });
drop.addEventListener('dragleave', () => drop.classList.remove('over'));
drop.addEventListener('drop', async (e) => {
  e.preventDefault();
  drop.classList.remove('over');
  const file = e.dataTransfer.files[0];
  if (!file) return;
  if (await isAvatarFile(file)) return loadAvatarFile(file); // an avatar dropped here is fine too
  processVideo(file);
});

// A .glb / .gltf / .vrm by name, or any file that starts like a GLB ("glTF": a VRM is one).
async function isAvatarFile(file) {
  if (/\.(glb|gltf|vrm)$/i.test(file.name)) return true;
  const head = new Uint8Array(await file.slice(0, 4).arrayBuffer());
  return String.fromCharCode(...head) === 'glTF';
}
$('video-file').addEventListener('change', () => { const file = takeFile($('video-file')); if (file) processVideo(file); });
$('cancel').addEventListener('click', () => controller?.abort());

async function processVideo(file) {
  if (controller) return;
  showError('');
  if (avatar.stream) $('stop').click();
  controller = new AbortController();
  $('start').disabled = true; // one job at a time: live tracking waits for the video
  $('progress').hidden = false;
  $('result').hidden = true;
  const started = performance.now();
  try {
    const result = await avatar.processVideo(file, {
      signal: controller.signal,
      onProgress: ({ done, total, fps: rate }) => {
        $('progress-bar').value = total ? done / total : 0;
        const left = rate > 0 ? (total - done) / rate : 0;
        $('progress-text').textContent = `${done} / ${total} frames · ${rate.toFixed(0)} frames/s · ${left.toFixed(0)} s left`;
      },
    });
    if (result.cancelled) return status(`Cancelled after ${result.frames} frames.`);
    showResult(file, result, (performance.now() - started) / 1000);
  } catch {
    // the element reported it; nothing else changed
  } finally {
    controller = null;
    $('progress').hidden = true;
    $('start').disabled = Boolean(avatar.stream);
  }
}

function showResult(file, result, seconds) {
  const { frames, source, curves } = result;
  const faces = curves.face.reduce((a, b) => a + b, 0);
  const realTime = source.fps > 0 ? frames / source.fps / seconds : 0;
  $('result-text').textContent = `${file.name}: ${frames} frames (${source.width}×${source.height}, ${source.fps.toFixed(2)} fps) in ${seconds.toFixed(1)} s — ${realTime.toFixed(1)}× real time. Face in ${faces} frames${faces < frames ? `; ${frames - faces} without (marked grey)` : ''}.`;
  $('result').hidden = false;
  timeline.show(curves);
  if (videoUrl) URL.revokeObjectURL(videoUrl);
  videoUrl = URL.createObjectURL(file);
  camera.hidden = true;
  playback.hidden = false;
  playback.src = videoUrl;
  ctx.clearRect(0, 0, overlay.width, overlay.height);
  followPlayback();
}

// The avatar plays the recorded result in sync with the video (frame by frame where supported).
// One loop for the page's life: it follows whatever the playback element shows.
let following = false;
function followPlayback() {
  if (following) return;
  following = true;
  const show = (mediaTime) => {
    if (playback.hidden || !avatar.recording) return;
    const i = avatar.recordedFrameAt(mediaTime * 1000);
    avatar.showRecordedFrame(i);
    timeline.cursor(i);
    showRecordedReadout(i);
  };
  const schedule = () => (playback.requestVideoFrameCallback
    ? playback.requestVideoFrameCallback((now, meta) => { show(meta.mediaTime); schedule(); })
    : requestAnimationFrame(() => { show(playback.currentTime); schedule(); }));
  playback.addEventListener('seeked', () => show(playback.currentTime)); // also while paused
  schedule();
}

function showRecordedReadout(i) {
  const c = avatar.recording?.curves;
  if (!c || i < 0) return;
  if (!c.face[i]) return status(`Frame ${i}: no face (the avatar holds, then eases to neutral).`);
  status(`Frame ${i}`);
  bars.update(c.aus.subarray(i * AU_NAMES.length, (i + 1) * AU_NAMES.length));
  $('angles').textContent = Array.from(c.yawPitchRoll.subarray(i * 3, i * 3 + 3), (v) => `${v.toFixed(0)}°`).join(' / ');
}

// .glb: plain glTF (Blender, assimp, any engine) or meshopt-compressed (three.js, Babylon.js; smaller);
// .vrma (shown instead of the .glb buttons while the avatar is a VRM): a VRM Animation, any VRM plays it
for (const [id, format, options, file] of [['dl-glb', 'glb', {}, 'aumotion.glb'], ['dl-glb-meshopt', 'glb', { compress: 'meshopt' }, 'aumotion-meshopt.glb'],
  ['dl-vrma', 'vrma', {}, 'aumotion.vrma'], ['dl-json', 'json', {}, 'aumotion.json'], ['dl-csv', 'csv', {}, 'aumotion.csv']]) {
  $(id).addEventListener('click', async () => {
    $(id).disabled = true;
    try {
      const blob = await avatar.download(format, options);
      const a = Object.assign(document.createElement('a'), { href: URL.createObjectURL(blob), download: file });
      a.click();
      setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
    } catch (err) {
      showError(`The .${format} could not be made: ${err.message}`);
    } finally {
      $(id).disabled = false;
    }
  });
}
