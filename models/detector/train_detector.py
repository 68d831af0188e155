#!/usr/bin/env python3
"""Trains the face detector (models/face_detector.onnx) from MediaPipe teacher labels + hand labels.

    python3 models/detector/teacher_labels.py     # once: teacher labels -> /tmp/aumotion_detector/labels
    python3 models/detector/mp68.py               # once: the 478 -> 68 point map (models/detector/mp_to_68.json)
    python3 models/detector/train_detector.py     # defaults rebuild what ships (seed 0, 1 thread)

Targets are the 68-point landmark box (hand labels on landmarks/train, else MediaPipe's mesh mapped to
the 68 points) and the eye-line roll. Every sample is a composite made on the fly: a labelled photo or
video frame warped so one face lands at a random scale (6-120 % of the input height), position (partly
outside allowed), roll and mirror, over a face-free background (non-face regions of the training
photos/frames, procedural textures), sometimes with a second face pasted, an occluder at the chin, and
light/colour/noise/blur/JPEG degradation. Held out (never sampled): landmarks/val, the evaluation split
of faces/utkface and faces/expressions (common.is_eval) and the evaluation video clips
(common.VIDEO_EVAL_CLIPS).
"""
import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import CACHE, ROOT, load_labels, read_rgb  # noqa: E402
from mp68 import mp_to_68, pick_face  # noqa: E402
from net import FaceDetNet, STRIDES, export_onnx, fuse_bn  # noqa: E402

IN_W, IN_H = 160, 128
LEVEL_RANGES = {8: (0, 30), 16: (22, 68), 32: (52, 1e9)}   # sqrt(w*h) of the box, input px
LOSS_W = {"size": 2.0, "roll": 1.0}   # regression weights (set from the command line)
NEG_FRAC = [0.15]                     # share of pure-background samples


# ------------------------------------------------------------------------------------------------
# Sources

def load_sources(sets, max_per_set=None):
    """[(rgb, [pts68 ...])] of training images with at least one labelled face; and face-free pool."""
    sources = []
    for name in sets:
        items = load_labels(name)
        items = [it for it in items if it["split"] == "train"]
        if max_per_set:
            items = items[:max_per_set]
        frames = {}
        if name == "video":
            want = {}
            for it in items:
                want.setdefault(it["path"], set()).add(it["frame"])
            for path, idx in want.items():
                cap = cv2.VideoCapture(path)
                i = 0
                while True:
                    ok, bgr = cap.read()
                    if not ok:
                        break
                    if i in idx:
                        frames[(path, i)] = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
                    i += 1
        for it in items:
            faces = [mp_to_68(m) for m in it["teacher"]]
            if "pts68" in it:
                gt = it["pts68"]
                mine = pick_face(it["teacher"], gt)
                faces = [gt] + [mp_to_68(m) for m in it["teacher"] if m is not mine]
            if not faces:
                continue
            rgb = frames[(it["path"], it["frame"])] if name == "video" else read_rgb(it["path"])
            sources.append((rgb, faces))
    return sources


def face_free_mask(shape, faces, grow=1.35):
    h, w = shape
    m = np.ones((h, w), bool)
    for p in faces:
        x0, y0 = p.min(0)
        x1, y1 = p.max(0)
        cx, cy, s = (x0 + x1) / 2, (y0 + y1) / 2, max(x1 - x0, y1 - y0) * grow
        m[max(0, int(cy - s * 0.75)):max(0, int(cy + s * 0.6)), max(0, int(cx - s * 0.6)):max(0, int(cx + s * 0.6))] = False
    return m


def background_pool(sources, rng, n=3000, min_side=24):
    """Face-free crops of the training images (rectangles that avoid every labelled face)."""
    pool = []
    tries = 0
    while len(pool) < n and tries < n * 20:
        tries += 1
        rgb, faces = sources[rng.integers(len(sources))]
        h, w = rgb.shape[:2]
        if min(h, w) < min_side / 0.6 + 1:
            continue
        free = face_free_mask((h, w), faces)
        cw = int(rng.uniform(min_side, w * 0.6))
        ch = int(rng.uniform(min_side, h * 0.6))
        x, y = int(rng.uniform(0, w - cw)), int(rng.uniform(0, h - ch))
        if free[y:y + ch, x:x + cw].all():
            pool.append(rgb[y:y + ch, x:x + cw].copy())
    return pool


def procedural(rng, h, w):
    k = rng.integers(5)
    if k == 0:   # smooth colour noise
        s = rng.integers(2, 12)
        img = rng.uniform(0, 255, (s, s, 3)).astype(np.float32)
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_CUBIC)
    elif k == 1:  # stripes / checker
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        f = rng.uniform(0.05, 0.6)
        a = rng.uniform(0, np.pi)
        v = np.sin((xx * np.cos(a) + yy * np.sin(a)) * f)
        if rng.random() < 0.5:
            v = v * np.sin((xx * np.sin(a) - yy * np.cos(a)) * f)
        c0, c1 = rng.uniform(0, 255, 3), rng.uniform(0, 255, 3)
        img = (v[..., None] > 0) * c0 + (v[..., None] <= 0) * c1
    elif k == 2:  # gradient
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        t = (xx * rng.uniform(-1, 1) + yy * rng.uniform(-1, 1)) / max(h, w)
        img = rng.uniform(0, 255, 3) + t[..., None] * rng.uniform(-200, 200, 3)
    elif k == 3:  # pixel noise
        img = rng.uniform(0, 255, (h, w, 3))
    else:  # random rectangles / ellipses
        img = np.full((h, w, 3), rng.uniform(0, 255, 3), np.float32)
        for _ in range(rng.integers(3, 15)):
            c = tuple(float(v) for v in rng.uniform(0, 255, 3))
            p = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
            if rng.random() < 0.5:
                cv2.circle(img, p, int(rng.uniform(3, w / 3)), c, -1)
            else:
                cv2.rectangle(img, p, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), c, -1)
    return np.clip(img, 0, 255).astype(np.uint8)


def background(rng, pool, h=IN_H, w=IN_W):
    if rng.random() < 0.7 and pool:
        b = pool[rng.integers(len(pool))]
        if rng.random() < 0.5:
            b = b[:, ::-1]
        return cv2.resize(b, (w, h), interpolation=cv2.INTER_LINEAR)
    return procedural(rng, h, w)


# ------------------------------------------------------------------------------------------------
# Composites

def sample_scale(rng):
    u = rng.random()
    if u < 0.3:
        return rng.uniform(0.55, 1.25)      # tight: the face fills the frame (forehead/chin cut)
    if u < 0.7:
        return math.exp(rng.uniform(math.log(0.2), math.log(0.6)))
    return math.exp(rng.uniform(math.log(0.06), math.log(0.2)))


def sample_roll(rng):
    return rng.normal(0, 10) if rng.random() < 0.65 else rng.uniform(-50, 50)


def warp_face(rng, rgb, faces, k, size, roll, centre, flip):
    """Affine that maps face k of rgb to `size` (box height, px) at `centre` with `roll` degrees."""
    p = faces[k]
    x0, y0 = p.min(0)
    x1, y1 = p.max(0)
    s = size / max(x1 - x0, y1 - y0, 1.0)
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    a = math.radians(roll)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) * s
    if flip:
        R = R @ np.diag([-1.0, 1.0])
    t = np.array(centre) - R @ c
    M = np.concatenate([R, t[:, None]], 1)
    out = cv2.warpAffine(rgb, M, (IN_W, IN_H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    h, w = rgb.shape[:2]
    mask = cv2.warpAffine(np.ones((h, w), np.float32), M, (IN_W, IN_H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    pts = [(q @ R.T + t) for q in faces]
    if flip:
        pts = [q[FLIP68] for q in pts]
    return out, mask, pts


FLIP68 = np.array(list(range(16, -1, -1)) + list(range(26, 16, -1)) + [27, 28, 29, 30] + [35, 34, 33, 32, 31] +
                  [45, 44, 43, 42, 47, 46] + [39, 38, 37, 36, 41, 40] + [54, 53, 52, 51, 50, 49, 48] +
                  [59, 58, 57, 56, 55] + [64, 63, 62, 61, 60] + [67, 66, 65])


def degrade(rng, img):
    x = img.astype(np.float32)
    if rng.random() < 0.1:
        g = x @ np.array([0.299, 0.587, 0.114], np.float32)
        x = np.repeat(g[..., None], 3, 2)
    if rng.random() < 0.5:   # colour cast / white balance
        x *= rng.uniform(0.7, 1.3, 3).astype(np.float32)
    if rng.random() < 0.3:   # side light
        yy, xx = np.mgrid[0:IN_H, 0:IN_W].astype(np.float32)
        a = rng.uniform(0, 2 * np.pi)
        t = ((xx - IN_W / 2) * math.cos(a) + (yy - IN_H / 2) * math.sin(a)) / IN_W
        x *= np.clip(1 + t * rng.uniform(0.5, 1.8), 0.15, 2.0)[..., None]
    u = rng.random()
    if u < 0.25:             # dark
        x *= rng.uniform(0.2, 0.5)
    elif u < 0.45:           # bright / contrast
        x = (x - 128) * rng.uniform(0.5, 1.4) + 128 + rng.uniform(-40, 40)
    if rng.random() < 0.2:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.4, 1.4))
    if rng.random() < 0.35:  # sensor noise (shot + read)
        sig = rng.uniform(2, 14)
        x += rng.normal(0, 1, x.shape).astype(np.float32) * (sig * np.sqrt(np.clip(x, 1, 255) / 64.0) if rng.random() < 0.5 else sig)
    x = np.clip(x, 0, 255).astype(np.uint8)
    if rng.random() < 0.35:
        ok, enc = cv2.imencode(".jpg", x[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(rng.uniform(20, 90))])
        x = cv2.imdecode(enc, cv2.IMREAD_COLOR)[..., ::-1]
    return x


def occlude(rng, img, pts, pool):
    """A hand-like occluder (a face-free crop or skin-ish blob) over the lower face."""
    p = pts
    x0, y0 = p.min(0)
    x1, y1 = p.max(0)
    w, h = x1 - x0, y1 - y0
    cx = rng.uniform(x0, x1)
    cy = rng.uniform(y0 + 0.6 * h, y1 + 0.2 * h)
    rw, rh = int(max(3, w * rng.uniform(0.2, 0.5))), int(max(3, h * rng.uniform(0.15, 0.35)))
    mask = np.zeros(img.shape[:2], np.float32)
    cv2.ellipse(mask, (int(cx), int(cy)), (rw, rh), rng.uniform(0, 180), 0, 360, 1.0, -1)
    if rng.random() < 0.5 and pool:
        patch = cv2.resize(pool[rng.integers(len(pool))], (IN_W, IN_H))
    else:
        patch = np.full_like(img, 0)
        patch[:] = (rng.uniform(120, 240), rng.uniform(80, 190), rng.uniform(60, 170))
    m = cv2.GaussianBlur(mask, (0, 0), 1.0)[..., None]
    return (img * (1 - m) + patch * m).astype(np.uint8)


def make_sample(rng, sources, pool):
    bg = background(rng, pool)
    boxes = []   # list of pts68 arrays in input coordinates
    if rng.random() < NEG_FRAC[0]:   # pure negative
        return degrade(rng, bg), []
    n_faces = 1 if rng.random() < 0.75 else 2
    img = bg.astype(np.float32)
    for f in range(n_faces):
        rgb, faces = sources[rng.integers(len(sources))]
        k = rng.integers(len(faces))
        size = sample_scale(rng) * IN_H if f == 0 else math.exp(rng.uniform(math.log(0.08), math.log(0.45))) * IN_H
        # centre: anywhere in frame; tight faces may be partly outside
        mx = 0.5 * size * (0.2 if size > 0.5 * IN_H else 0.6)
        cx = rng.uniform(-0.15 * size + mx, IN_W + 0.15 * size - mx) if size < IN_W else rng.uniform(IN_W * 0.3, IN_W * 0.7)
        cy = rng.uniform(mx, IN_H - mx) if size < 0.8 * IN_H else rng.uniform(IN_H * 0.25, IN_H * 0.75)
        out, mask, pts = warp_face(rng, rgb, faces, k, size, sample_roll(rng), (cx, cy), rng.random() < 0.5)
        if f > 0:   # the second face must not overlap the first
            b = pts[k]
            if any(iou(boxof(b), boxof(q)) > 0 or overlap(boxof(b), boxof(q)) for q in boxes):
                continue
        if rng.random() < 0.5:
            mask = cv2.GaussianBlur(mask, (0, 0), rng.uniform(0.5, 2.0))
        img = img * (1 - mask[..., None]) + out.astype(np.float32) * mask[..., None]
        for q in pts:
            bq = boxof(q)
            cxq, cyq = (bq[0] + bq[2]) / 2, (bq[1] + bq[3]) / 2
            vis = mask[int(np.clip(cyq, 0, IN_H - 1)), int(np.clip(cxq, 0, IN_W - 1))]
            if -0.1 * IN_W < cxq < 1.1 * IN_W and -0.1 * IN_H < cyq < 1.1 * IN_H and vis > 0.5:
                boxes.append(q)
    img = np.clip(img, 0, 255).astype(np.uint8)
    if boxes and rng.random() < 0.15:
        img = occlude(rng, img, boxes[0], pool)
    if rng.random() < 0.15:      # letterbox bar (a frame whose aspect differs from the input)
        bar = int(rng.uniform(4, 24))
        if rng.random() < 0.5:
            img[IN_H - bar:] = 0
        else:
            img[:, IN_W - bar:] = 0
    return degrade(rng, img), boxes


def boxof(p):
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def iou(a, b):
    iw = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter + 1e-9)


def overlap(a, b, grow=0.3):
    wa, wb = a[2] - a[0], b[2] - b[0]
    return not (a[2] + grow * wa < b[0] - grow * wb or b[2] + grow * wb < a[0] - grow * wa or
                a[3] + grow * wa < b[1] - grow * wb or b[3] + grow * wb < a[1] - grow * wa)


# ------------------------------------------------------------------------------------------------
# Targets and loss

def targets(boxes_pts):
    """Per level: heat [H,W], reg [6,H,W], weight [H,W]."""
    out = []
    for s in STRIDES:
        gh, gw = IN_H // s, IN_W // s
        heat = np.zeros((gh, gw), np.float32)
        reg = np.zeros((6, gh, gw), np.float32)
        wt = np.zeros((gh, gw), np.float32)
        lo, hi = LEVEL_RANGES[s]
        for p in boxes_pts:
            b = boxof(p)
            bw, bh = b[2] - b[0], b[3] - b[1]
            sz = math.sqrt(max(bw * bh, 1.0))
            if not (lo <= sz < hi):
                continue
            cx, cy = (b[0] + b[2]) / 2 / s, (b[1] + b[3]) / 2 / s
            i0 = int(np.clip(math.floor(cx), 0, gw - 1))
            j0 = int(np.clip(math.floor(cy), 0, gh - 1))
            sig = max(0.6, 0.12 * sz / s)
            r = int(math.ceil(2.5 * sig))
            er = p[36:42].mean(0)
            el = p[42:48].mean(0)
            a = math.atan2(el[1] - er[1], el[0] - er[0])
            for j in range(max(0, j0 - r), min(gh, j0 + r + 1)):
                for i in range(max(0, i0 - r), min(gw, i0 + r + 1)):
                    g = math.exp(-((i - i0) ** 2 + (j - j0) ** 2) / (2 * sig * sig))
                    heat[j, i] = max(heat[j, i], g)
                    if abs(i - i0) <= 1 and abs(j - j0) <= 1 and g > wt[j, i]:
                        wt[j, i] = g
                        reg[:, j, i] = (cx - (i + 0.5), cy - (j + 0.5), math.log(bw / (4 * s)), math.log(bh / (4 * s)),
                                        math.cos(a), math.sin(a))
            heat[j0, i0] = 1.0
        out.append((heat, reg, wt))
    return out


def loss_fn(outs, tg):
    total_pos = sum(float((t[0] == 1).sum()) for t in tg)
    npos = max(1.0, total_pos)
    lh = lr = 0.0
    for o, (heat, reg, wt) in zip(outs, tg):
        logit = o[:, 0]
        p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
        pos = (heat == 1).float()
        neg = 1 - pos
        lpos = -(pos * (1 - p) ** 2 * torch.log(p)).sum()
        lneg = -(neg * (1 - heat) ** 4 * p ** 2 * torch.log(1 - p)).sum()
        lh = lh + lpos + lneg
        w = wt.unsqueeze(1)
        d = (o[:, 1:7] - reg).abs()
        d[:, 2:4] *= LOSS_W["size"]
        d[:, 4:6] *= LOSS_W["roll"]
        lr = lr + (d * w).sum()
    return lh / npos, lr / npos


def batch(rng, sources, pool, n):
    xs, tgs = [], [[], [], []]
    for _ in range(n):
        img, bx = make_sample(rng, sources, pool)
        xs.append(img)
        for l, t in enumerate(targets(bx)):
            tgs[l].append(t)
    x = torch.from_numpy(np.stack(xs)).permute(0, 3, 1, 2).float() / 127.5 - 1.0
    tg = []
    for l in range(3):
        h = torch.from_numpy(np.stack([t[0] for t in tgs[l]]))
        r = torch.from_numpy(np.stack([t[1] for t in tgs[l]]))
        w = torch.from_numpy(np.stack([t[2] for t in tgs[l]]))
        tg.append((h, r, w))
    return x, tg


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=36.0, help="training time budget (wall clock)")
    ap.add_argument("--steps", type=int, default=4800, help="fixed step count (0: as many as fit in --minutes)")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sets", default="lm_train,utk,expr,video")
    ap.add_argument("--out", default=str(ROOT / "models" / "face_detector.onnx"))
    ap.add_argument("--ckpt", default=str(CACHE / "detector.pt"))
    ap.add_argument("--preview", action="store_true", help="write a sheet of training composites and exit")
    ap.add_argument("--size-weight", type=float, default=2.0, help="weight of the log box size loss")
    ap.add_argument("--roll-weight", type=float, default=1.0, help="weight of the roll (cos, sin) loss")
    ap.add_argument("--neg-frac", type=float, default=0.15, help="share of face-free samples")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    LOSS_W.update(size=args.size_weight, roll=args.roll_weight)
    NEG_FRAC[0] = args.neg_frac
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    sources = load_sources(args.sets.split(","))
    pool = background_pool(sources, rng)
    print(f"{len(sources)} source images, {len(pool)} background crops ({time.time()-t0:.0f}s)", flush=True)
    if args.preview:
        tiles = []
        for _ in range(24):
            img, bx = make_sample(rng, sources, pool)
            img = img.copy()
            for p in bx:
                b = boxof(p).astype(int)
                cv2.rectangle(img, (b[0], b[1]), (b[2], b[3]), (0, 255, 0), 1)
            tiles.append(img)
        rows = [np.concatenate(tiles[i:i + 6], 1) for i in range(0, 24, 6)]
        cv2.imwrite(str(CACHE / "preview.jpg"), np.concatenate(rows, 0)[..., ::-1])
        return
    model = FaceDetNet()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    budget = args.minutes * 60
    step, t_start = 0, time.time()
    est_steps = args.steps or 10 ** 9
    hist = []
    while True:
        el = time.time() - t_start
        if args.steps and step >= args.steps:
            break
        if not args.steps and el >= budget:
            break
        frac = step / args.steps if args.steps else el / budget
        lr = args.lr * (min(1.0, step / 200) * 0.5 * (1 + math.cos(math.pi * min(1.0, frac))))
        for g in opt.param_groups:
            g["lr"] = lr
        x, tg = batch(rng, sources, pool, args.batch)
        model.train()
        outs = model(x)
        lh, lr_ = loss_fn(outs, tg)
        loss = lh + lr_
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        opt.step()
        hist.append((float(lh), float(lr_)))
        step += 1
        if step % 100 == 0:
            h = np.mean(hist[-100:], 0)
            print(f"step {step} {el/60:.1f} min lr {lr:.5f} heat {h[0]:.3f} reg {h[1]:.3f}", flush=True)
        if step % 1000 == 0:
            torch.save(model.state_dict(), args.ckpt)
    torch.save(model.state_dict(), args.ckpt)
    model.eval()
    export_onnx(model, args.out)
    print(f"trained {step} steps in {(time.time()-t_start)/60:.1f} min; wrote {args.out}", flush=True)


if __name__ == "__main__":
    main()
