#!/usr/bin/env python3
"""Train the 68-point SDM cascade on ../shared/data/landmarks/train and write models/sdm68.bin.

    bash wasm/build-native.sh && python3 models/train_sdm.py

Features come from the native C++ core (models/tools/native.py), i.e. the code the browser runs.
Every face is used twice (as is and mirrored with the 68-point left/right swap) with several
initial shapes that mimic run time: the mean shape in a face box (upright, noisy centre and
scale, as a detector gives) and the mean shape at the previous frame's similarity (tracking).
"""
import argparse
import json
import math
import struct
import sys
import time
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent / "detector"))
import native  # noqa: E402
from landmarks import load_set, mirrored, nme_outer_eye  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PATCH_SIZES = [0.50, 0.38, 0.30, 0.24, 0.19]  # canonical units: outer-eye distance = 1
RANK = 48
# Stage k is fitted only on the samples still within FIT_MAX_NME[k] of their face: starts that a stage
# before did not bring near it (a wrong detector roll or box) would pull the later, fine stages' least
# squares toward corrections that neither converge them nor help the rest (None: all samples).
FIT_MAX_NME = (None, 0.25, 0.15, 0.10, 0.10)
INIT_PATTERN = ("haar", "detector", "detector", "track", "track")  # kinds of training starts, see sample_inits
MAGIC, VERSION = b"AUSD", 1


def similarity(src, dst):
    """Least-squares (a, b, tx, ty) mapping src onto dst; same formula as geometry.hpp."""
    ms, md = src.mean(0), dst.mean(0)
    s, d = src - ms, dst - md
    sxx = (s ** 2).sum()
    a = (s * d).sum() / sxx
    b = (s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]).sum() / sxx
    return np.array([a, b, md[0] - (a * ms[0] - b * ms[1]), md[1] - (b * ms[0] + a * ms[1])], np.float32)


def apply_sim(sim, pts):
    a, b, tx, ty = sim
    return np.stack([a * pts[:, 0] - b * pts[:, 1] + tx, b * pts[:, 0] + a * pts[:, 1] + ty], 1)


def canonical(shape):
    """Centroid at 0, outer eye corners on the x axis, 1 unit apart."""
    c = shape - shape.mean(0)
    v = c[45] - c[36]
    ang, scale = math.atan2(v[1], v[0]), np.linalg.norm(v)
    ca, sa = math.cos(-ang) / scale, math.sin(-ang) / scale
    return np.stack([ca * c[:, 0] - sa * c[:, 1], sa * c[:, 0] + ca * c[:, 1]], 1).astype(np.float32)


def mean_shape(shapes):
    ref = canonical(shapes[0])
    for _ in range(6):
        ref = canonical(np.mean([apply_sim(similarity(s, ref), s) for s in shapes], 0))
    return ref


def box_of(shape):
    x0, y0 = shape.min(0)
    x1, y1 = shape.max(0)
    return np.array([x0, y0, x1 - x0, y1 - y0], np.float32)


def prior_from_pairs(mean, boxes, shapes):
    """Mean placement of the mean shape in a box (dx, dy, scale in box widths) and its spread."""
    rows = []
    for box, shape in zip(boxes, shapes):
        a, b, tx, ty = similarity(mean, shape)
        x, y, w, h = box
        rows.append([(tx - (x + w / 2)) / w, (ty - (y + h / 2)) / w, math.hypot(a, b) / w])
    rows = np.array(rows)
    return rows.mean(0), rows.std(0)


def place_in_box(mean, box, prior):
    x, y, w, h = box
    dx, dy, sc = prior
    return apply_sim(np.array([sc * w, 0, x + w * (0.5 + dx), y + w * dy + h / 2], np.float32), mean)


def sample_inits(mean, gt, rng, count, box_noise, starts=(), start_pool=(), pattern=INIT_PATTERN):
    """Initial shapes as run time makes them, the i-th of the kind pattern[i % len(pattern)]: "haar",
    upright in a noisy box (box_noise = its centre and log-scale spread); "detector", at the face
    detector's acquisition starts (`starts`: this face's own, relative to it; else any face's from
    `start_pool`; see detector_start_pool); "track", at the previous frame's similarity."""
    a, b, tx, ty = similarity(mean, gt)
    s, theta = math.hypot(a, b), math.atan2(b, a)
    out = []
    for i in range(count):
        kind = pattern[i % len(pattern)]
        if kind == "track":
            th, sc, sd = theta + rng.normal(0, math.radians(4)), s * math.exp(rng.normal(0, 0.04)), 0.04 * s
        elif kind == "haar" or not len(start_pool):
            th, sc, sd = 0.0, s * math.exp(rng.normal(0, box_noise[1])), box_noise[0] * s
        else:
            pool = starts if len(starts) and rng.random() < 0.5 else start_pool
            rel_s, rel_t = pool[rng.integers(len(pool))]
            # a little jitter, so a face's few measured starts are not learned as points
            turn = rng.normal(0, math.radians(3))
            rel_s *= complex(math.cos(turn), math.sin(turn)) * math.exp(rng.normal(0, 0.03))
            rel_t += complex(*rng.normal(0, 0.03, 2))
            g, t = complex(a, b), complex(tx, ty)
            out.append(apply_sim(sim_of(g * rel_s, g * rel_t + t), mean))
            continue
        sim = np.array([sc * math.cos(th), sc * math.sin(th), tx + rng.normal(0, sd), ty + rng.normal(0, sd)], np.float32)
        out.append(apply_sim(sim, mean))
    return out


def centred_in(shape, face):
    """Whether the shape's centroid lies in the labelled face's landmark box (so it is that face's start
    or fit, not another face's in the photo)."""
    (x0, y0), (x1, y1), (cx, cy) = face.min(0), face.max(0), shape.mean(0)
    return bool(x0 <= cx <= x1 and y0 <= cy <= y1)


def sim_of(scale_rot, shift):
    """(a, b, tx, ty) of z -> scale_rot * z + shift, points as complex numbers."""
    return np.array([scale_rot.real, scale_rot.imag, shift.real, shift.imag], np.float32)


def relative_start(mean, gt, start):
    """The start's similarity relative to the face's own (z -> rel_s * z + rel_t in the mean shape's
    frame, outer-eye distance 1): independent of where the face is, how large and how rolled."""
    ga, gb, gx, gy = similarity(mean, gt)
    sa, sb, sx, sy = similarity(mean, start)
    g = complex(ga, gb)
    return complex(sa, sb) / g, (complex(sx, sy) - complex(gx, gy)) / g


def mirrored_start(rel):
    """The same start for the mirrored face (x -> -x in the mean shape's frame)."""
    return rel[0].conjugate(), -rel[1].conjugate()


def detector_start_pool(rgbs, shapes, mean, prior, rng, max_roll=math.radians(40), max_log_scale=0.4, max_shift=0.6):
    """Where the face detector's first three acquisition starts (refined, unrefined, axis-aligned:
    detector_runtime.acquire_starts; the roll sweep's deliberately rolled ones are left out) lie
    relative to each training face, photographed as is and rolled by a random angle up to 50 deg.
    An SDM trained only on upright starts in a slightly noisy box failed the acquire gate on rolled,
    profile and dark faces that it fits from their true box and roll (NME 3-6 %): the detector's box
    is ~0.2 outer-eye distances off (sd) and its roll up to 60 deg on rolled faces. Starts beyond
    max_roll / max_log_scale / max_shift are left out: no stage corrects them, the sweep does."""
    from common import rolled_copy
    from detector_runtime import OnnxDetector, acquire_starts
    detector = OnnxDetector(ROOT / "models" / "face_detector.onnx")
    per_face = []
    for rgb, gt in zip(rgbs, shapes):
        found = []
        for ang in (0.0, rng.uniform(-50, 50)):
            img, pts = rolled_copy(rgb, gt, ang) if ang else (rgb, gt)
            for upright, roll in acquire_starts(detector(np.ascontiguousarray(img)))[:3]:
                start = rolled_start(mean, np.array(upright, np.float32), roll, prior)
                if not centred_in(start, pts):
                    continue  # another face in the photo
                rel_s, rel_t = relative_start(mean, pts, start)
                if abs(math.atan2(rel_s.imag, rel_s.real)) < max_roll and abs(math.log(abs(rel_s))) < max_log_scale \
                        and abs(rel_t) < max_shift:
                    found.append((rel_s, rel_t))
        per_face.append(found)
    pooled = [r for f in per_face for r in f]
    rolls = np.degrees([math.atan2(r[0].imag, r[0].real) for r in pooled])
    stats = {"starts": len(pooled), "faces_with_starts": sum(bool(f) for f in per_face),
             "roll_error_sd_deg": float(rolls.std()), "log_scale_sd": float(np.std([math.log(abs(r[0])) for r in pooled])),
             "shift_sd": float(np.sqrt(np.mean([abs(r[1]) ** 2 for r in pooled]) / 2))}
    return per_face, pooled, stats


def stage_features(samples, shapes, mean, patch):
    X = np.empty((len(samples), 68 * 128), np.float32)
    for i, (img, cur) in enumerate(samples):
        native.features(img, cur, similarity(mean, cur), patch, X[i])
    return X


def canonical_targets(mean, shapes, gts):
    Y = np.empty((len(shapes), 136), np.float32)
    for i, (cur, gt) in enumerate(zip(shapes, gts)):
        a, b, _, _ = similarity(mean, cur)
        d = gt - cur
        n = a * a + b * b
        Y[i] = np.stack([(a * d[:, 0] + b * d[:, 1]) / n, (-b * d[:, 0] + a * d[:, 1]) / n], 1).reshape(-1)
    return Y


def ridge(X, Y, holdout_mask):
    """Ridge regression with the penalty picked on held-out images; returns W (D x 136), bias."""
    import torch  # here, not at the top: evaluate_detector.py and the gate's helpers need no torch
    Xt = torch.from_numpy(X)
    mx = Xt.mean(0)
    Yt = torch.from_numpy(Y)
    my = Yt.mean(0)
    Xt -= mx
    Yc = Yt - my
    ho = torch.from_numpy(holdout_mask)
    G_tr = (Xt[~ho].T @ Xt[~ho]).double()
    B_tr = (Xt[~ho].T @ Yc[~ho]).double()
    G_ho = (Xt[ho].T @ Xt[ho]).double()
    B_ho = (Xt[ho].T @ Yc[ho]).double()
    scale = float(torch.trace(G_tr + G_ho)) / X.shape[1]
    best = None
    for alpha in (0.1, 0.3, 1.0, 3.0):
        L = torch.linalg.cholesky(G_tr + alpha * scale * torch.eye(X.shape[1], dtype=torch.float64))
        W = torch.cholesky_solve(B_tr, L).float()
        err = float(((Xt[ho] @ W - Yc[ho]) ** 2).sum(1).mean())
        if best is None or err < best[0]:
            best = (err, alpha)
    L = torch.linalg.cholesky(G_tr + G_ho + best[1] * scale * torch.eye(X.shape[1], dtype=torch.float64))
    W = torch.cholesky_solve(B_tr + B_ho, L).float()
    Xt += mx  # restore caller's matrix
    bias = my - mx @ W
    return W.numpy(), bias.numpy(), best


def reduce_and_quantise(W, bias, Y, rank):
    """Rank-k basis of the training increments; int8 rows with per-row scales."""
    _, _, Vt = np.linalg.svd(Y[:: max(1, len(Y) // 8000)], full_matrices=False)
    P = Vt[:rank].T.astype(np.float32)  # 136 x k
    Wk = (W @ P).T  # k x D
    offset = bias @ P
    row_scale = np.abs(Wk).max(1) / 127.0
    q = np.clip(np.round(Wk / row_scale[:, None]), -127, 127).astype(np.int8)
    return P, offset.astype(np.float32), row_scale.astype(np.float32), q


def serialise(mean, priors, stages, conf):
    body = bytearray(MAGIC + struct.pack("<I", VERSION))
    body += struct.pack("<III", 68, len(stages), 128)
    body += mean.astype("<f4").tobytes()
    body += np.array(priors, "<f4").reshape(6).tobytes()
    for st in stages:
        body += struct.pack("<fI", st["patch"], st["q"].shape[0])
        body += st["basis"].astype("<f4").tobytes() + st["offset"].astype("<f4").tobytes()
        body += st["row_scale"].astype("<f4").tobytes() + st["q"].astype(np.int8).tobytes()
    body += struct.pack("<ffff", conf["bias"], conf["a"], conf["b"], conf["threshold"])
    body += conf["w"].astype("<f4").tobytes()
    body += struct.pack("<I", zlib.crc32(bytes(body)))
    return bytes(body)


def parse_model(data):
    """Inverse of serialise() for the parts retraining needs: mean, box priors, stages."""
    off = 8
    n, n_stages, dims = struct.unpack_from("<III", data, off)
    off += 12
    mean = np.frombuffer(data, "<f4", 2 * n, off).reshape(n, 2).copy()
    off += 8 * n
    priors = np.frombuffer(data, "<f4", 6, off).reshape(2, 3).copy()
    off += 24
    stages = []
    for _ in range(n_stages):
        patch, k = struct.unpack_from("<fI", data, off)
        off += 8
        basis = np.frombuffer(data, "<f4", 2 * n * k, off).reshape(2 * n, k).copy()
        off += 8 * n * k
        offset = np.frombuffer(data, "<f4", k, off).copy()
        off += 4 * k
        row_scale = np.frombuffer(data, "<f4", k, off).copy()
        off += 4 * k
        q = np.frombuffer(data, np.int8, k * n * dims, off).reshape(k, n * dims).copy()
        off += k * n * dims
        stages.append({"patch": float(np.float32(patch)), "basis": basis, "offset": offset, "row_scale": row_scale, "q": q})
    return mean, priors, stages


NO_CONF = {"bias": 0.0, "a": 0.0, "b": 0.0, "threshold": 0.5, "w": np.zeros(68 * 128, np.float32)}


def evaluate(model, grays, shapes, inits):
    errs, confs = [], []
    for img, gt, init in zip(grays, shapes, inits):
        pred, conf = model.fit(img, init)
        errs.append(nme_outer_eye(pred, gt))
        confs.append(conf)
    errs = np.array(errs)
    return {"nme_mean": float(errs.mean()), "nme_median": float(np.median(errs)),
            "failure_rate_10pct": float((errs > 0.10).mean()), "count": len(errs)}, errs, np.array(confs)


def dim_webcam(img, rng):
    """A dim room's webcam (gray or RGB uint8): darkened (x0.2-0.65), read and shot noise, then JPEG
    at a low quality (20-70), drawn at random per image. The confidence head must score a correct fit
    on such a frame as a face (and an off-face fit on it as not one): the tracker meets them."""
    import cv2
    x = img.astype(np.float32) * rng.uniform(0.2, 0.65)
    x = x + rng.normal(0, 1, x.shape) * (rng.uniform(1, 4) + rng.uniform(0.6, 1.6) * np.sqrt(x))
    x = np.clip(x, 0, 255).astype(np.uint8)
    ok, enc = cv2.imencode(".jpg", x, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(20, 71))])
    return np.ascontiguousarray(cv2.imdecode(enc, cv2.IMREAD_UNCHANGED))


ACQUIRE_REFITS = 2  # FaceTracker::acquireFrom: two more fits after the first, each from the last fit's similarity


def rolled_start(mean, upright, roll, prior):
    """The tracker's start for a detection (FaceTracker::initialFromRolledBox): the mean shape in the
    upright 68-landmark box, rolled about the box centre."""
    shape = place_in_box(mean, upright, prior)
    if not abs(roll) >= 0.02:
        return shape
    c = np.array([upright[0] + upright[2] / 2, upright[1] + upright[3] / 2], np.float32)
    R = np.array([[math.cos(roll), -math.sin(roll)], [math.sin(roll), math.cos(roll)]], np.float32)
    return ((shape - c) @ R.T + c).astype(np.float32)


def acquire_fit(model, mean, gray, init, refits=ACQUIRE_REFITS):
    """A fit from `init`, then `refits` more, each from the last fit's similarity (FaceTracker::acquire).
    Returns (shape, confidence, the start of the last fit)."""
    pred, conf = model.fit(gray, init)
    for _ in range(refits):
        init = apply_sim(similarity(mean, pred), mean)
        pred, conf = model.fit(gray, init)
    return pred, conf, init


def detector_fits(detector, model, mean, prior, rgb, gt):
    """What the face detector proposes on one view of a labelled face, fitted as FaceTracker::acquire
    does: (gray, start of the last fit, NME, whether the fit's centre lies inside the labelled face)."""
    from detector_runtime import acquire_starts
    gray = np.ascontiguousarray(native.rgb_to_gray(np.ascontiguousarray(rgb)))
    out = []
    # Without the scale sweep's starts (added to the runtime after the shipped head was trained on
    # these fits): the defaults rebuild the shipped model.
    for upright, roll in acquire_starts(detector(rgb), scale_sweep=False):
        pred, _, init = acquire_fit(model, mean, gray, rolled_start(mean, np.array(upright, np.float32), roll, prior))
        out.append((gray, init, nme_outer_eye(pred, gt), centred_in(pred, gt)))
    return out


def train_confidence(model, pre_model, mean, grays, shapes, seed, patch, rgbs=(), prior=None):
    """Linear face/not-face score on the features the last stage reads (at the shape before its
    update: the runtime reuses them, so confidence costs no extra HOG pass), Platt-calibrated.

    Positives: fits from realistic inits that converged. Negatives: fits started off the face
    (shifted, wrong scale, upside down, a small face inside the face, textureless/noise images),
    i.e. what tracking a face that left the frame, or a false detection, looks like. Every face
    counts twice: as photographed and through dim_webcam() (a head trained on clean photos only
    scored most correct fits on dark, noisy frames near 0).
    Its own generator (seeded from `seed`): a full training and --retrain-confidence give the same head."""
    rng = np.random.default_rng([seed, 2])
    feats, labels, near_miss = [], [], []
    for img0, gt in zip(grays, shapes):
        a, b, tx, ty = similarity(mean, gt)
        s = math.hypot(a, b)
        for img in (img0, dim_webcam(img0, rng)):
            cases = [(img, sample_inits(mean, gt, rng, 1, (0.06, 0.06))[0])]
            ang = rng.uniform(0, 2 * math.pi)
            shift = rng.uniform(0.9, 1.6) * s
            cases.append((img, apply_sim(np.array([s, 0, tx + shift * math.cos(ang), ty + shift * math.sin(ang)], np.float32), mean)))
            sc = s * (rng.uniform(0.3, 0.5) if rng.random() < 0.5 else rng.uniform(2.0, 3.0))
            cases.append((img, apply_sim(np.array([sc, 0, tx + rng.normal(0, 0.3 * s), ty + rng.normal(0, 0.3 * s)], np.float32), mean)))
            flipped = np.ascontiguousarray(img[::-1])
            cases.append((flipped, apply_sim(np.array([s, 0, tx, img.shape[0] - 1 - ty], np.float32), mean)))
            # a small "face" inside the face (an eye and brow, a nostril pair): what a detector
            # proposes on a close-up whose face fills the frame
            cx, cy = gt[rng.integers(68)] + rng.normal(0, 0.1 * s, 2)
            cases.append((img, apply_sim(np.array([s * rng.uniform(0.12, 0.35), 0, cx, cy], np.float32), mean)))
            for k, (im, init) in enumerate(cases):
                pred, _ = model.fit(im, init)
                err = nme_outer_eye(pred, gt) if k == 0 else 1.0
                if 0.08 < err < 0.25:
                    # ambiguous: neither a clean fit nor clearly off the face; not trained on, but
                    # the threshold below keeps the clearly wrong ones (> 12 %) out
                    if err > 0.12:
                        near_miss.append(last_stage_features(pre_model, mean, im, init, patch))
                    continue
                feats.append(last_stage_features(pre_model, mean, im, init, patch))
                labels.append(1.0 if err <= 0.08 else 0.0)
    if len(rgbs):
        from common import tight_crop
        from detector_runtime import OnnxDetector
        detector = OnnxDetector(ROOT / "models" / "face_detector.onnx")
        for rgb, gt in zip(rgbs, shapes):
            tight, tight_gt = tight_crop(rgb, gt)
            views = [(rgb, gt), (tight, tight_gt)]
            views += [(dim_webcam(v, rng), g) for v, g in views]
            for view, g in views:
                for gray, init, err, inside in detector_fits(detector, model, mean, prior, view, g):
                    if err <= 0.08 or (err >= 0.25 and inside):
                        feats.append(last_stage_features(pre_model, mean, gray, init, patch))
                        labels.append(1.0 if err <= 0.08 else 0.0)
                    elif 0.12 < err < 0.25:
                        near_miss.append(last_stage_features(pre_model, mean, gray, init, patch))
    for _ in range(len(grays) // 4):  # textureless and noise frames (lens cap, blank wall)
        kind = rng.integers(3)
        if kind == 0:
            im = np.full((256, 256), rng.integers(0, 256), np.uint8)
        elif kind == 1:
            im = rng.integers(0, 256, (256, 256)).astype(np.uint8)
        else:
            im = np.clip(rng.normal(128, 40, (32, 32)), 0, 255).astype(np.uint8).repeat(8, 0).repeat(8, 1)
        init = apply_sim(np.array([rng.uniform(40, 90), 0, rng.uniform(80, 176), rng.uniform(80, 176)], np.float32), mean)
        feats.append(last_stage_features(pre_model, mean, np.ascontiguousarray(im), init, patch))
        labels.append(0.0)
    X, y = np.array(feats), np.array(labels, np.float32)
    import torch
    Xt = torch.from_numpy(X).double()
    mx = Xt.mean(0)
    Xc = Xt - mx
    G = Xc.T @ Xc
    lam = 0.05 * float(torch.trace(G)) / X.shape[1]
    w = torch.linalg.solve(G + lam * torch.eye(X.shape[1], dtype=torch.float64), Xc.T @ torch.from_numpy(y - y.mean()).double())
    bias = float(y.mean() - mx @ w)
    score = (Xt @ w + bias).numpy()
    a, b = platt(score, y)
    calibrated = lambda raw: 1 / (1 + np.exp(-(a * raw + b)))
    p, p_near = calibrated(score), calibrated(np.array(near_miss) @ w.numpy() + bias)
    threshold = acquire_threshold(p[y > 0], p[y == 0])
    share = lambda q: round(float((q >= threshold).mean()), 5)
    return {"bias": bias, "a": a, "b": b, "threshold": threshold, "w": w.float().numpy()}, {
        "positives": int(y.sum()), "negatives": int(len(y) - y.sum()), "near_misses": len(near_miss), "threshold": threshold,
        "passing": {"positives": share(p[y > 0]), "negatives": share(p[y == 0]), "near_misses": share(p_near)}}


# The acquire threshold's bound on off-face fits: the SDM gate's bar is at most 0.01 false faces per
# image, and the detector leaves about one start off any face per image (its false boxes, each tried
# from up to 5 starts, on the evaluation sets: 0.03-0.37 boxes per image), so a share of 1 in 2000 such
# fits passing keeps false faces 20x under the bar.
MAX_OFF_FACE_PASS = 0.0005


def acquire_threshold(p_good, p_off_face):
    """The acquire threshold: the lowest (from 0.5 up) at which at most MAX_OFF_FACE_PASS of the fits
    started off the face (shifted, wrong scale, upside down, a small face inside the face, textureless)
    pass. Not higher: a fit of a real face that is a little off (a strong expression, a dim frame)
    scores 0.9-0.99, and a rejected face is lost, while a fit on the face that is off is refined by
    the acquisition's refits and by tracking. (Youden's J against near misses, fits 12-25 % off,
    chose the grid's top, 0.99, and lost those faces.)"""
    grid = np.round(np.arange(0.5, 0.995, 0.01), 2)
    ok = [t for t in grid if (p_off_face >= t).mean() <= MAX_OFF_FACE_PASS]
    return float(ok[0] if ok else grid[-1])


def last_stage_features(pre_model, mean, img, init, patch):
    """Features the last stage computes: at the output of all stages but the last."""
    pre, _ = pre_model.fit(img, init)
    return native.features(img, pre, similarity(mean, pre), patch).copy()


def platt(score, y, iters=50):
    """1-D logistic regression p = sigmoid(a*score + b) by Newton's method."""
    a, b = 1.0, 0.0
    for _ in range(iters):
        z = np.clip(a * score + b, -30, 30)
        p = 1 / (1 + np.exp(-z))
        g = np.array([((p - y) * score).sum(), (p - y).sum()])
        wgt = p * (1 - p) + 1e-9
        H = np.array([[(wgt * score * score).sum(), (wgt * score).sum()], [(wgt * score).sum(), wgt.sum()]]) + 1e-6 * np.eye(2)
        step = np.linalg.solve(H, g)
        a, b = a - step[0], b - step[1]
        if np.abs(step).max() < 1e-8:
            break
    return float(a), float(b)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "models" / "sdm68.bin"))
    ap.add_argument("--inits", type=int, default=10, help="initial shapes per face (and per mirror); 10 shipped")
    ap.add_argument("--init-pattern", default=",".join(INIT_PATTERN), help="kinds of the starts in turn (haar, detector, track)")
    ap.add_argument("--limit", type=int, default=None, help="use only the first N training faces (debug)")
    ap.add_argument("--metrics", default=str(ROOT / "models" / "sdm68.metrics.json"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--evaluate", action="store_true", help="only re-measure the existing --out model on landmarks/val")
    ap.add_argument("--retrain-confidence", action="store_true", help="keep the stages of --out, retrain its confidence head")
    ap.add_argument("--teacher-faces", default="", help="also train on these photo sets' training split with the teacher's "
                    "points (expr,utk: models/detector/teacher_labels.py's cache); none shipped")
    ap.add_argument("--teacher-per-set", type=int, default=1000, help="faces taken from each --teacher-faces set")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    if args.evaluate:
        return evaluate_existing(args)
    if args.retrain_confidence:
        return retrain_confidence(args)
    import torch
    torch.set_num_threads(max(1, torch.get_num_threads()))
    t0 = time.time()

    grays, shapes, names, rgbs = load_set("train", args.limit, colour=True)
    vgrays, vshapes, _ = load_set("val")
    print(f"loaded {len(grays)} train / {len(vgrays)} val faces in {time.time() - t0:.1f}s", flush=True)
    mean = mean_shape(shapes + [mirrored(g, s)[1] for g, s in zip(grays, shapes)])
    gt_prior, gt_spread = prior_from_pairs(mean, [box_of(s) for s in shapes], shapes)
    det_prior, det_noise, det_stats = detector_prior(mean, grays, shapes)
    # The mean shape and both box priors stay those of the hand labels; the teacher's faces only add
    # training fits (stages and confidence head).
    grays, shapes, rgbs = with_teacher_faces(args, grays, shapes, rgbs)
    # Box-init noise: the detector's measured spread (centre, log-scale), with a floor.
    box_noise = (max(0.06, float(det_noise[0])), max(0.06, float(det_noise[1])))
    print("box noise (centre, log-scale):", box_noise, "detector:", det_stats, flush=True)

    pattern = tuple(args.init_pattern.split(","))
    if pattern[0] != "haar" or not set(pattern) <= {"haar", "detector", "track"}:
        raise SystemExit(f"--init-pattern {args.init_pattern}: kinds are haar, detector, track, haar first "
                         "(the confidence head's positives are the first kind)")
    face_starts, start_pool, start_stats = detector_start_pool(rgbs, shapes, mean, gt_prior, rng)
    start_pool += [mirrored_start(r) for r in start_pool]
    print("detector starts:", start_stats, flush=True)

    samples, gts, cur, image_ids = [], [], [], []
    for idx, (g, s) in enumerate(zip(grays, shapes)):
        own = face_starts[idx]
        for img, gt, starts in ((g, s, own), (*mirrored(g, s), [mirrored_start(r) for r in own])):
            for init in sample_inits(mean, gt, rng, args.inits, box_noise, starts, start_pool, pattern):
                samples.append(img)
                gts.append(gt)
                cur.append(init)
                image_ids.append(idx)
    holdout = (np.array(image_ids) % 7) == 0
    print(f"{len(samples)} training samples", flush=True)

    stages = []
    vinits = [place_in_box(mean, box_of(s), gt_prior) for s in vshapes]
    sample_nme = np.array([nme_outer_eye(c, g) for c, g in zip(cur, gts)])  # of the starts, then after each stage
    for k, patch in enumerate(PATCH_SIZES):
        ts = time.time()
        X = stage_features(list(zip(samples, cur)), gts, mean, patch)
        Y = canonical_targets(mean, cur, gts)
        fit = sample_nme <= FIT_MAX_NME[k] if FIT_MAX_NME[k] is not None else np.ones(len(cur), bool)
        W, bias, (ho_err, alpha) = ridge(X[fit], Y[fit], holdout[fit]) if not fit.all() else ridge(X, Y, holdout)
        P, offset, row_scale, q = reduce_and_quantise(W, bias, Y[fit], RANK)
        stages.append({"patch": patch, "basis": P, "offset": offset, "row_scale": row_scale, "q": q})
        pred = (X @ (q.astype(np.float32) * row_scale[:, None]).T + offset) @ P.T
        for i in range(len(cur)):
            a, b, _, _ = similarity(mean, cur[i])
            d = pred[i].reshape(68, 2)
            cur[i] = cur[i] + np.stack([a * d[:, 0] - b * d[:, 1], b * d[:, 0] + a * d[:, 1]], 1)
        sample_nme = np.array([nme_outer_eye(c, g) for c, g in zip(cur, gts)])
        train_nme = sample_nme.mean()
        model = native.Model(serialise(mean, [gt_prior, det_prior], stages, NO_CONF))
        val, _, _ = evaluate(model, vgrays, vshapes, vinits)
        print(f"stage {k}: fitted on {fit.mean():.3f} of the samples, patch {patch} alpha {alpha} holdout-mse {ho_err:.5f} train NME {train_nme:.4f} "
              f"val NME {val['nme_mean']:.4f} fail {val['failure_rate_10pct']:.3f} ({time.time() - ts:.0f}s)", flush=True)
        del X

    model = native.Model(serialise(mean, [gt_prior, det_prior], stages, NO_CONF))
    pre_model = native.Model(serialise(mean, [gt_prior, det_prior], stages[:-1], NO_CONF))
    conf, conf_counts = train_confidence(model, pre_model, mean, grays, shapes, args.seed, PATCH_SIZES[-1], rgbs, gt_prior)
    data = serialise(mean, [gt_prior, det_prior], stages, conf)
    Path(args.out).write_bytes(data)
    metrics = evaluate_all(native.Model(data), mean, vgrays, vshapes, gt_prior, det_prior)
    metrics.update({"train_faces": len(grays), "samples": len(samples), "patch_sizes": PATCH_SIZES, "rank": RANK, "fit_max_nme": FIT_MAX_NME, "init_pattern": pattern, "inits": args.inits,
                    "detector_on_train": det_stats, "cnn_detector_starts": start_stats, "confidence_training": conf_counts, "bytes": len(data),
                    "train_seconds": round(time.time() - t0)})
    Path(args.metrics).write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps(metrics, indent=2))


def with_teacher_faces(args, grays, shapes, rgbs):
    """The training faces plus, with --teacher-faces, photos of the detector's sets (`expr`, `utk`),
    training split only, with one face the teacher found: its 478 points mapped to the 68
    (models/detector/mp68.py; mapped-68 NME 0.036 against the hand labels of landmarks/val). Every
    k-th by id, --teacher-per-set of each. -> (grays, shapes, rgbs)"""
    if not args.teacher_faces:
        return grays, shapes, rgbs
    from common import load_labels, read_rgb
    from mp68 import mp_to_68
    grays, shapes, rgbs = list(grays), list(shapes), list(rgbs)
    added = 0
    for name in args.teacher_faces.split(","):
        items = sorted((it for it in load_labels(name) if it["split"] == "train" and len(it["teacher"]) == 1),
                       key=lambda it: it["id"])
        for it in items[::max(1, len(items) // args.teacher_per_set)][:args.teacher_per_set]:
            pts = mp_to_68(it["teacher"][0])
            if np.linalg.norm(pts[36] - pts[45]) < 16:
                continue
            rgb = read_rgb(it["path"])
            grays.append(np.ascontiguousarray(native.rgb_to_gray(rgb)))
            shapes.append(pts)
            rgbs.append(rgb)
            added += 1
    print(f"+ {added} teacher-labelled faces ({args.teacher_faces})", flush=True)
    return grays, shapes, rgbs


def retrain_confidence(args):
    data = Path(args.out).read_bytes()
    mean, (gt_prior, det_prior), stages = parse_model(data)
    if serialise(mean, [gt_prior, det_prior], stages, NO_CONF)[:-4 - (4 * 4 + 4 * 68 * 128)] != data[:-4 - (4 * 4 + 4 * 68 * 128)]:
        raise SystemExit("parse_model/serialise round trip failed")
    grays, shapes, _, rgbs = load_set("train", args.limit, colour=True)
    grays, shapes, rgbs = with_teacher_faces(args, grays, shapes, rgbs)
    model = native.Model(serialise(mean, [gt_prior, det_prior], stages, NO_CONF))
    pre_model = native.Model(serialise(mean, [gt_prior, det_prior], stages[:-1], NO_CONF))
    conf, counts = train_confidence(model, pre_model, mean, grays, shapes, args.seed, stages[-1]["patch"], rgbs, gt_prior)
    Path(args.out).write_bytes(serialise(mean, [gt_prior, det_prior], stages, conf))
    metrics = json.loads(Path(args.metrics).read_text()) if Path(args.metrics).exists() else {}
    metrics["confidence_training"] = counts
    Path(args.metrics).write_text(json.dumps(metrics, indent=2) + "\n")
    evaluate_existing(args)


def evaluate_existing(args):
    """Re-measures a trained model with the current native build (e.g. after a core change)."""
    data = Path(args.out).read_bytes()
    model = native.Model(data)
    mean = np.frombuffer(data, "<f4", 136, 20).reshape(68, 2)
    gt_prior, det_prior = np.frombuffer(data, "<f4", 6, 20 + 136 * 4).reshape(2, 3)
    vgrays, vshapes, _ = load_set("val")
    metrics = json.loads(Path(args.metrics).read_text()) if Path(args.metrics).exists() else {}
    metrics.update(evaluate_all(model, mean, vgrays, vshapes, gt_prior, det_prior))
    Path(args.metrics).write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps({k: metrics[k] for k in ("val_from_landmark_box", "val_from_detector")}, indent=2))


def detector_prior(mean, grays, shapes):
    """Box prior and noise of our own face detector, measured on the training faces."""
    if not hasattr(native.lib, "au_train_detect") or not (ROOT / "models" / "face_detector.bin").exists():
        print("WARNING: no face detector yet; using the landmark-box prior for detector inits")
        prior, spread = prior_from_pairs(mean, [box_of(s) for s in shapes], shapes)
        return prior, (0.08, 0.08), {"recall": None}
    det = native.Detector((ROOT / "models" / "face_detector.bin").read_bytes())
    boxes, hits = [], []
    for g, s in zip(grays, shapes):
        best = match_detection(det.detect(g), s)
        if best is not None:
            boxes.append(best)
            hits.append(s)
    prior, spread = prior_from_pairs(mean, boxes, hits)
    noise = (float(np.hypot(spread[0], spread[1]) / prior[2] / math.sqrt(2)), float(spread[2] / prior[2]))
    return prior, noise, {"recall": len(hits) / len(grays), "prior": prior.tolist(), "spread": spread.tolist()}


def match_detection(dets, shape):
    """The detection that overlaps the landmarks best (AFW crops can hold a second face)."""
    lb = box_of(shape)
    cx, cy = lb[0] + lb[2] / 2, lb[1] + lb[3] / 2
    best, best_d = None, None
    for x, y, w, h, _ in dets:
        if not (x <= cx <= x + w and y <= cy <= y + h) or not (0.5 < w / max(lb[2], 1) < 2.5):
            continue
        d = math.hypot(x + w / 2 - cx, y + h / 2 - cy)
        if best is None or d < best_d:
            best, best_d = np.array([x, y, w, h], np.float32), d
    return best


def evaluate_all(model, mean, vgrays, vshapes, gt_prior, det_prior):
    gt_inits = [place_in_box(mean, box_of(s), gt_prior) for s in vshapes]
    from_gt, _, _ = evaluate(model, vgrays, vshapes, gt_inits)
    if not hasattr(native.lib, "au_train_detect"):
        return {"val_from_landmark_box": from_gt}
    det = native.Detector((ROOT / "models" / "face_detector.bin").read_bytes())
    dgrays, dshapes, dinits = [], [], []
    for g, s in zip(vgrays, vshapes):
        box = match_detection(det.detect(g), s)
        if box is not None:
            dgrays.append(g)
            dshapes.append(s)
            dinits.append(place_in_box(mean, box, det_prior))
    from_det, _, _ = evaluate(model, dgrays, dshapes, dinits)
    from_det["detector_recall"] = len(dgrays) / len(vgrays)
    return {"val_from_landmark_box": from_gt, "val_from_detector": from_det}


if __name__ == "__main__":
    main()
