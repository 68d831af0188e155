"""Python twin of web/src/faceDetector.js: letterbox + bilinear resize, onnxruntime, decode, NMS.
Used by the evaluation; the browser module implements the same steps (tests/face-detector.test.js
checks they agree on committed images)."""
import math
import sys
from pathlib import Path

import cv2
import numpy as np

IN_W, IN_H = 160, 128
STRIDES = (8, 16, 32)


def input_size(w, h, max_w=IN_W, max_h=IN_H):
    """The frame is scaled to fit max_w x max_h (aspect kept), then padded to multiples of 32."""
    s = min(max_w / w, max_h / h)
    rw, rh = max(1, round(w * s)), max(1, round(h * s))
    return s, rw, rh, int(math.ceil(rw / 32) * 32), int(math.ceil(rh / 32) * 32)


def bilinear(rgb, s, rw, rh):
    """Bilinear resample with the pixel-centre convention (as cv2.INTER_LINEAR and the JS module)."""
    h, w = rgb.shape[:2]
    xs = (np.arange(rw) + 0.5) / s - 0.5
    ys = (np.arange(rh) + 0.5) / s - 0.5
    xs = np.clip(xs, 0, w - 1)
    ys = np.clip(ys, 0, h - 1)
    x0 = np.floor(xs).astype(int)
    y0 = np.floor(ys).astype(int)
    x1 = np.minimum(x0 + 1, w - 1)
    y1 = np.minimum(y0 + 1, h - 1)
    fx = (xs - x0)[None, :, None]
    fy = (ys - y0)[:, None, None]
    a = rgb.astype(np.float32)
    top = a[y0][:, x0] * (1 - fx) + a[y0][:, x1] * fx
    bot = a[y1][:, x0] * (1 - fx) + a[y1][:, x1] * fx
    return top * (1 - fy) + bot * fy


def preprocess(rgb, max_w=IN_W, max_h=IN_H):
    h, w = rgb.shape[:2]
    s, rw, rh, pw, ph = input_size(w, h, max_w, max_h)
    x = np.full((ph, pw, 3), -1.0, np.float32)
    x[:rh, :rw] = bilinear(rgb, s, rw, rh) / 127.5 - 1.0
    return x.transpose(2, 0, 1)[None].copy(), s


def iou(a, b):
    iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / (a[2] * a[3] + b[2] * b[3] - inter + 1e-9)


_min_box_side = None


def min_box_side():
    """The smallest face box side (px) the tracker's acquire() takes: the core's own value (abi.hpp
    kMinBoxSide, reported by au_abi_json), read from the native build once."""
    global _min_box_side
    if _min_box_side is None:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "au"))
        import tracker  # noqa: E402  (loads build/native/libaumotion.so, or says how to build it)
        _min_box_side = tracker.abi()["minBoxSide"]
    return _min_box_side


def is_start_box(box, w, h, zoom):
    """Whether a detection can start a fit (faceDetector.js isStartBox): at least min_box_side() px and,
    from the zoomed-out pass, centred on the frame rather than on the black around it."""
    side = min_box_side()
    if not (box[2] >= side and box[3] >= side):
        return False
    cx, cy = box[0] + box[2] / 2, box[1] + box[3] / 2
    return zoom == 1 or (0 <= cx < w and 0 <= cy < h)


def decode(outs, scale, threshold=0.25, nms_iou=0.45, max_faces=8, frame=None):
    """-> list of dict(box=[x, y, w, h] in frame pixels (the 68-landmark box), score, roll (radians)).
    `frame` = (width, height, zoom, ox, oy): boxes moved from the canvas to the frame and kept only
    where is_start_box (the detector's passes; the refinement decodes its crop without it)."""
    dets = []
    for o, s in zip(outs, STRIDES):
        o = o[0]
        logit = o[0]
        gh, gw = logit.shape
        p = 1 / (1 + np.exp(-logit))
        pad = np.pad(p, 1, constant_values=0)
        mx = np.max([pad[j:j + gh, i:i + gw] for j in range(3) for i in range(3)], 0)
        for j, i in zip(*np.nonzero((p >= threshold) & (p >= mx))):
            cx = (i + 0.5 + o[1, j, i]) * s
            cy = (j + 0.5 + o[2, j, i]) * s
            bw = math.exp(o[3, j, i]) * 4 * s
            bh = math.exp(o[4, j, i]) * 4 * s
            roll = math.atan2(o[6, j, i], o[5, j, i])
            box = [(cx - bw / 2) / scale, (cy - bh / 2) / scale, bw / scale, bh / scale]
            if frame is not None:
                fw, fh, zoom, ox, oy = frame
                box = [box[0] - ox, box[1] - oy, box[2], box[3]]
                if not is_start_box(box, fw, fh, zoom):
                    continue
            dets.append(dict(box=box, score=float(p[j, i]), roll=roll, level=s))
    dets.sort(key=lambda d: -d["score"])
    keep = []
    for d in dets:
        if all(iou(d["box"], k["box"]) < nms_iou for k in keep):
            keep.append(d)
        if len(keep) >= max_faces:
            break
    return keep


# Refinement input (pixels, square; a multiple of 32). 64 against 96 (evaluate_detector.py, CAL re-measured
# for each): SDM-gated recall up on 6 sets (lm_val 98.7 -> 99.1 %, small 97.3 -> 98.2 %, yaw 92.5 -> 95.0 %),
# 1 face fewer of 1,528 expression photos, and the refinement pass 0.75 instead of 1.34 ms (Node).
REFINE_SIZE = 64
CAL = (0.0019, 0.0128, 0.9893, 0.9683)   # refined upright box: centre offset (x, y in box sides), size factors (w, h)
REFINE_FACE = 40.0      # the face's upright box side in the refinement input


def upright_size(box, roll):
    """Upright box (w, h) of a face whose axis-aligned box is `box` at `roll` (aspect 1)."""
    c, s = abs(math.cos(roll)), abs(math.sin(roll))
    side = 0.5 * (box[2] + box[3]) / (c + s)
    return side, side


REFINE_BELOW = 56.0     # refine a detection whose box side is under this many input pixels,
REFINE_ROLL = 0.17      # or whose roll is over this (radians): large upright faces gain little from it


def needs_refine(det, scale):
    side = 0.5 * (det["box"][2] + det["box"][3]) * scale
    return side < REFINE_BELOW or abs(det["roll"]) > REFINE_ROLL


def with_upright(det, refinable=False):
    """An unrefined detection's upright box: same centre, upright_size() sides."""
    x, y, w, h = det["box"]
    side, _ = upright_size(det["box"], det["roll"])
    return dict(det, refined=False, refinable=refinable, upright=[x + w / 2 - side / 2, y + h / 2 - side / 2, side, side])


def refine_warp(rgb, cx, cy, side, roll, size=None, face=None):
    """The face re-sampled upright at a canonical scale: crop pixel (i, j) <- frame A @ (i, j) + t
    (pixel-index coordinates, bilinear, black outside the frame). Returns the crop and (A, t)."""
    size = size or REFINE_SIZE
    face = face or REFINE_FACE
    k = face / max(side, 1.0)
    c, s = math.cos(roll) / k, math.sin(roll) / k
    A = np.array([[c, -s], [s, c]], np.float64)
    half = size / 2.0
    t = np.array([cx - 0.5, cy - 0.5]) + A @ np.array([0.5 - half, 0.5 - half])
    M = np.concatenate([A, t[:, None]], 1)
    crop = cv2.warpAffine(rgb, M, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return crop, A, t


def refine(sess, rgb, det, size=None):
    """Second pass on an upright, canonical-scale crop around a detection: a more accurate box and roll."""
    size = size or REFINE_SIZE
    x, y, w, h = det["box"]
    cx, cy = x + w / 2, y + h / 2
    side, _ = upright_size(det["box"], det["roll"])
    crop, A, t = refine_warp(rgb, cx, cy, side, det["roll"], size)
    inp = (crop.astype(np.float32) / 127.5 - 1.0).transpose(2, 0, 1)[None].copy()
    outs = sess.run(None, {"image": inp})
    cands = decode(outs, 1.0, threshold=0.2, max_faces=4)
    half = size / 2.0
    best = None
    for q in cands:
        qx, qy = q["box"][0] + q["box"][2] / 2, q["box"][1] + q["box"][3] / 2
        dist = math.hypot(qx - half, qy - half)
        if dist < 0.35 * REFINE_FACE and (best is None or q["score"] > best[1]["score"]):
            best = (dist, q)
    if best is None:
        return with_upright(det)
    q = best[1]
    qc = np.array([q["box"][0] + q["box"][2] / 2, q["box"][1] + q["box"][3] / 2])
    # crop continuous coords -> frame continuous coords
    p = A @ (qc - 0.5) + t + 0.5
    scale = math.hypot(A[0, 0], A[1, 0])
    wu, hu = q["box"][2] * scale, q["box"][3] * scale
    roll = det["roll"] + q["roll"]
    # calibration (measured on landmarks/train by calibrate_refine.py): upright box vs the 68-point box
    wu, hu = wu * CAL[2], hu * CAL[3]
    cr, sr = math.cos(roll), math.sin(roll)
    p = p + np.array([cr * CAL[0] * wu - sr * CAL[1] * hu, sr * CAL[0] * wu + cr * CAL[1] * hu])
    c, s = abs(cr), abs(sr)
    W, H = wu * c + hu * s, wu * s + hu * c
    return dict(box=[p[0] - W / 2, p[1] - H / 2, W, H], score=det["score"], roll=roll, level=det["level"],
                refined=True, upright=[p[0] - wu / 2, p[1] - hu / 2, wu, hu], score2=q["score"],
                first=dict(box=list(det["box"]), roll=det["roll"]))


ACQUIRE_MIN_SCORE = 0.3   # weaker detections are not tried: the SDM gate alone let a wristwatch through
# Radians added to the best detection's roll for the last starts. The four after +-0.6 (fits are cheap
# since the integer SDM regression): SDM-gated recall rolled 93.3 -> 95.1 %, dark 96.0 -> 96.4 %, small
# 98.2 -> 98.7 %, no other set lower, no more false positives (evaluate_detector.py).
ROLL_SWEEP = (0.6, -0.6, 0.3, -0.3, 1.0, -1.0)
ROLL_SWEEP_MIN_SCORE = 0.5  # only a detection this sure gets them (each failing start costs three fits)
# Sizes of the best detection's upright box for the very last starts (same centre and roll): the
# refined box's side is ~13 % (sigma) off the 68-point box, and a start a fifth too small or too large
# can fail where this one fits. Run only when every other start failed, gated like the roll sweep.
# evaluate_detector.py's gated recall: dark 98.2 -> 98.7 %, faces/expressions 97.6 -> 97.7 %, faces/utkface
# 99.2 -> 99.3 %, video 99.7 -> 100 %, no set lower, false positives unchanged; no face acquired in 255
# face-free frames (photo windows and a face-free clip) that reach it.
SCALE_SWEEP = (0.8, 0.9, 1.12, 1.25)


def acquire_starts(dets, max_starts=6, min_score=ACQUIRE_MIN_SCORE, scale_sweep=True):
    """SDM starts for FaceTracker.acquire, best first (web/src/faceDetector.js acquireStarts): each
    detection's upright box + roll; for the best one also its unrefined box + roll and its axis-aligned
    box upright (on landmarks/val these rescue profile, dark and rolled faces whose refined start fails),
    and last, when it scores ROLL_SWEEP_MIN_SCORE, its box at its roll + each ROLL_SWEEP (its roll
    estimate is 30-80 deg off on some faces rolled 45 deg), then its upright box scaled by each
    SCALE_SWEEP at its own roll (`scale_sweep=False` leaves those out: the SDM's training data)."""
    return [start for start, _ in acquire_starts_owned(dets, max_starts, min_score, scale_sweep)]


def acquire_starts_owned(dets, max_starts=6, min_score=ACQUIRE_MIN_SCORE, scale_sweep=True, sweeps=True):
    """acquire_starts() with the index (among the detections tried) of the detection each start is from
    (`sweeps=False`: without the roll and scale sweeps, the first try of a deferred refinement)."""
    out = []
    tried = [d for d in dets if d["score"] >= min_score]
    for i, d in enumerate(tried):
        out.append(((d["upright"], d["roll"]), i))
        if i == 0:
            f = d.get("first", d)
            if d.get("refined"):
                out.append(((with_upright(dict(f, level=0))["upright"], f["roll"]), 0))
            out.append(((list(f["box"]), 0.0), 0))
    out = out[:max_starts]
    if tried and sweeps:
        out += sweep_starts_owned(tried[0], scale_sweep)
    return out


def sweep_starts_owned(d, scale_sweep=True):
    """The best detection's roll sweep, then scale sweep, when it scores ROLL_SWEEP_MIN_SCORE."""
    if not d["score"] >= ROLL_SWEEP_MIN_SCORE:
        return []
    out = []
    for dr in ROLL_SWEEP:
        roll = d["roll"] + dr
        out.append(((with_upright(dict(d, roll=roll))["upright"], roll), 0))
    if scale_sweep:
        x, y, w, h = d["upright"]
        for k in SCALE_SWEEP:
            out.append((([x + w * (1 - k) / 2, y + h * (1 - k) / 2, w * k, h * k], d["roll"]), 0))
    return out


def refined_starts_owned(refined, others=(), max_starts=6, min_score=ACQUIRE_MIN_SCORE):
    """After a deferred refinement, once the best detection's unrefined starts failed: the starts
    acquire_starts_owned([refined] + others) makes less those two (the refined upright box, the other
    detections', the sweeps around the refined one; web/src/faceDetector.js refinedStarts)."""
    rest = [d for d in others if d["score"] >= min_score][:max_starts - (3 if refined.get("refined") else 2)]
    # a refinement that found nothing returns the unrefined detection, whose upright box already failed
    head = [((refined["upright"], refined["roll"]), 0)] if refined.get("refined") else []
    return head + [((d["upright"], d["roll"]), i + 1) for i, d in enumerate(rest)] + sweep_starts_owned(refined)


class OnnxDetector:
    def __init__(self, path, threshold=0.25):
        import onnxruntime as ort
        o = ort.SessionOptions()
        o.intra_op_num_threads = 1
        o.inter_op_num_threads = 1
        self.sess = ort.InferenceSession(str(path), sess_options=o, providers=["CPUExecutionProvider"])
        self.threshold = threshold

    def __call__(self, rgb, threshold=None, max_w=IN_W, max_h=IN_H, refine_top=1, zoom_out=1, defer_refine=False):
        """Faces in `rgb`, best first; `zoom_out` = ZOOM_OUT: the zoomed-out pass (zoomed_out());
        `defer_refine` (the pipeline's re-acquisition, web/src/pipeline.js detectAndAcquire): refine nothing
        now; one that needs it comes back `refinable`, for self.refine() when its unrefined starts fail."""
        canvas, (ox, oy) = zoomed_out(rgb, zoom_out) if zoom_out != 1 else (rgb, (0, 0))
        x, s = preprocess(canvas, max_w, max_h)
        outs = self.sess.run(None, {"image": x})
        h, w = rgb.shape[:2]
        dets = decode(outs, s, self.threshold if threshold is None else threshold, frame=(w, h, zoom_out, ox, oy))
        # refined from the frame itself (black outside it, as the canvas is)
        return [refine(self.sess, rgb, d) if i < refine_top and needs_refine(d, s) and not defer_refine
                else with_upright(d, refinable=i < refine_top and needs_refine(d, s)) for i, d in enumerate(dets)]

    def refine(self, rgb, det):
        """A `refinable` detection of `rgb` refined (web/src/faceDetector.js refineDetection)."""
        return dict(refine(self.sess, rgb, det), refinable=False)


# A face that fills the frame or more (a user leaning in, a profile picture with the forehead cut)
# is larger than the faces the network proposes well: on tight crops of landmarks/val its detections
# land on an eye. The zoomed-out pass sees the frame centred on a black canvas this many times its
# size, so such a face is half the canvas (web/src/faceDetector.js ZOOM_OUT; when the pipeline runs
# it: web/src/pipeline.js, evaluate_detector.py).
ZOOM_OUT = 2
# On the first frame after reset() a plain-pass fit scoring under this also gets the zoomed-out pass and
# the more confident fit is kept: on a tight crop the plain pass can fit an eye that passes the gate
# (web/src/faceDetector.js CONFIDENT_FIT; evaluate_detector.py).
CONFIDENT_FIT = 0.97


def mirrored_start(shape, width):
    """An acquire start (upright 68-point box, roll) on a frame from a fit `shape` (68 x 2) on its mirror
    image: x -> width - 1 - x, the outer eye corners 36 and 45 swapped (web/src/faceDetector.js mirroredStart)."""
    pts = np.array(shape, np.float64)
    pts[:, 0] = width - 1 - pts[:, 0]
    v = pts[36] - pts[45]                     # the frame's 45 minus its 36: they swap in the mirror
    roll = math.atan2(v[1], v[0])
    c, s = math.cos(roll), math.sin(roll)
    ctr = pts.mean(0)
    d = pts - ctr
    u, w = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    mu, mv = (u.min() + u.max()) / 2, (w.min() + w.max()) / 2
    bx, by = ctr[0] + c * mu - s * mv, ctr[1] + s * mu + c * mv
    sw, sh = u.max() - u.min(), w.max() - w.min()
    return [float(bx - sw / 2), float(by - sh / 2), float(sw), float(sh)], float(roll)


def zoomed_out(rgb, zoom):
    """The frame centred on a black canvas `zoom` (a whole number) times its size, and its offset (x, y) there."""
    h, w = rgb.shape[:2]
    canvas = np.zeros((h * zoom, w * zoom) + rgb.shape[2:], rgb.dtype)
    ox, oy = (w * zoom - w) // 2, (h * zoom - h) // 2
    canvas[oy:oy + h, ox:ox + w] = rgb
    return canvas, (ox, oy)
