// The live page: camera -> aumotion pipeline -> landmark overlay, head angles, AU bars.
import { createAumotion, AU_NAMES } from '../pipeline.js';

const $ = (id) => document.getElementById(id);
const video = $('video'), overlay = $('overlay'), ctx = overlay.getContext('2d', { willReadFrequently: true });
const grab = document.createElement('canvas').getContext('2d', { willReadFrequently: true });
const meters = AU_NAMES.map((name) => {
  const li = document.createElement('li');
  li.innerHTML = `<span>${name}</span><meter min="0" max="1" value="0"></meter>`;
  $('au-bars').append(li);
  return li.querySelector('meter');
});

function showError(message) {
  $('error').textContent = message;
  $('error').hidden = false;
}

let pipeline = null;
createAumotion().then((p) => {
  pipeline = p;
  $('status').textContent = 'Ready.';
}, (err) => {
  $('status').textContent = 'Models failed to load.';
  showError(err.message);
});

async function startCamera() {
  if (!navigator.mediaDevices?.getUserMedia) return showError('This browser has no camera access (getUserMedia is unavailable; a secure https:// or localhost page is needed).');
  try {
    video.srcObject = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 }, audio: false });
  } catch (err) {
    const why = err.name === 'NotAllowedError' ? 'camera permission was denied' : err.name === 'NotFoundError' ? 'no camera was found' : err.message;
    return showError(`Cannot start the camera: ${why}.`);
  }
  await video.play();
  $('start').disabled = true;
  requestAnimationFrame(loop);
}

let last = performance.now(), fps = 0, busy = false;
async function loop() {
  requestAnimationFrame(loop);
  if (!pipeline || busy || video.readyState < 2) return;
  busy = true;
  const w = video.videoWidth, h = video.videoHeight;
  if (grab.canvas.width !== w) { grab.canvas.width = w; grab.canvas.height = h; overlay.width = w; overlay.height = h; }
  grab.drawImage(video, 0, 0, w, h);
  const pixels = grab.getImageData(0, 0, w, h);
  const t0 = performance.now();
  const frame = await pipeline.process(pixels.data, w, h, t0);
  const t1 = performance.now();
  draw(frame, w, h);
  const now = performance.now();
  fps = 0.9 * fps + 0.1 * (1000 / (now - last));
  last = now;
  $('fps').textContent = fps.toFixed(0);
  $('ms-track').textContent = (t1 - t0).toFixed(1);
  busy = false;
}

function draw(frame, w, h) {
  ctx.clearRect(0, 0, w, h);
  if (!frame.face) {
    $('status').textContent = 'No face in view.';
    return;
  }
  $('status').textContent = `Face (${frame.mode}, confidence ${frame.confidence.toFixed(2)})`;
  if ($('show-landmarks').checked) {
    ctx.fillStyle = '#3cf06e';
    for (let i = 0; i < 68; i++) ctx.fillRect(frame.landmarks[2 * i] - 1.5, frame.landmarks[2 * i + 1] - 1.5, 3, 3);
  }
  const [yaw, pitch, roll] = frame.pose.yawPitchRoll;
  $('angles').textContent = `${yaw.toFixed(0)}° / ${pitch.toFixed(0)}° / ${roll.toFixed(0)}°`;
  if (frame.aus) frame.aus.forEach((v, k) => { meters[k].value = v; });
}

$('start').addEventListener('click', startCamera);
