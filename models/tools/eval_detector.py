#!/usr/bin/env python3
"""Evaluates the C++ face detector (wasm/src/face_detector.cpp + models/face_detector.bin) against
the landmark sets and against OpenCV's own CascadeClassifier on the same pixels.

    python3 models/tools/eval_detector.py                 # val + train, all settings, with OpenCV
    python3 models/tools/eval_detector.py --sets val --neighbors 3 --sides 320 --no-opencv

What it does:
  * builds wasm/tools/detect_pgm.cpp natively (g++ -O2 -std=c++17 -Iwasm/src) into /tmp;
  * converts every ../shared/data/landmarks/<set>/*.jpg to grayscale (OpenCV's BT.601 weights, the
    same as aumotion::rgbaToGray) and writes it as PGM under /tmp; the `val640` set is the val crops
    scaled to 480x480 and reflect-padded to a 640x480 "webcam frame";
  * ground truth is the bounding box of the 68 landmarks (.pts, 1-indexed -> 0-indexed);
  * a detection hits when IoU(det, landmark box) >= 0.3, or when its centre is inside the landmark
    box and sqrt(det area) / sqrt(box area) is within [0.5, 2]. Recall = images whose face is hit;
    FP/image = detections hitting nothing (AFW crops in train can hold a second, unlabelled face,
    so train FP is an upper bound);
  * OpenCV gets exactly our working image (cv2.resize INTER_AREA to the same size when the input is
    downscaled), the same float32 scale factor, minNeighbors and minimum window, single-threaded;
  * writes models/tools/detector_box_stats.json: over our hits on train with the default options,
    where the landmark box sits relative to the detection box (the tracker places the mean shape
    with it).
"""
import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "landmarks"
TMP = Path("/tmp/aumotion_eval_detector")
BINARY = TMP / "detect_pgm"
MODEL = ROOT / "models" / "face_detector.bin"
CASCADE_XML = ROOT / "models" / "third_party" / "haarcascade_frontalface_default.xml"
STATS_OUT = ROOT / "models" / "tools" / "detector_box_stats.json"
SCALE_FACTOR = 1.1  # DetectOptions default; OpenCV gets float32(1.1) so both use the same pyramid


# ------------------------------------------------------------------------------------------------
# Data

def read_pts(path):
    lines = Path(path).read_text().split("\n")
    start = lines.index("{") + 1
    return np.array([list(map(float, l.split())) for l in lines[start:start + 68]], np.float64) - 1.0


def landmark_box(pts):
    x0, y0 = pts.min(axis=0)
    x1, y1 = pts.max(axis=0)
    return np.array([x0, y0, x1 - x0, y1 - y0])


def to_webcam_frame(gray, shape):
    """Scales a 256x256 crop to 480x480 and reflect-pads it to 640x480 (a webcam-sized frame)."""
    s = 480.0 / gray.shape[0]
    big = cv2.resize(gray, (480, 480), interpolation=cv2.INTER_LINEAR)
    frame = cv2.copyMakeBorder(big, 0, 0, 80, 80, cv2.BORDER_REFLECT_101)
    pts = (shape + 0.5) * s - 0.5
    pts[:, 0] += 80
    return frame, pts


def prepare(set_name):
    """Writes PGMs for a set; returns a list of (pgm_path, gray, landmark_box)."""
    src = "val" if set_name == "val640" else set_name
    folder = DATA / src
    if not folder.is_dir():
        raise SystemExit(f"{folder} not found")
    out_dir = TMP / set_name
    out_dir.mkdir(parents=True, exist_ok=True)
    items = []
    for pts_path in sorted(folder.glob("*.pts")):
        img_path = pts_path.with_suffix(".jpg")
        gray = cv2.cvtColor(cv2.imread(str(img_path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)
        pts = read_pts(pts_path)
        if set_name == "val640":
            gray, pts = to_webcam_frame(gray, pts)
        pgm = out_dir / (pts_path.stem + ".pgm")
        if not pgm.exists():
            cv2.imwrite(str(pgm), gray)
        items.append((pgm, gray, landmark_box(pts)))
    return items


# ------------------------------------------------------------------------------------------------
# Detectors

def build():
    TMP.mkdir(parents=True, exist_ok=True)
    cmd = ["g++", "-O2", "-std=c++17", "-Wall", "-Wextra", f"-I{ROOT / 'wasm/src'}",
           str(ROOT / "wasm/tools/detect_pgm.cpp"), str(ROOT / "wasm/src/face_detector.cpp"), "-o", str(BINARY)]
    subprocess.run(cmd, check=True)


def run_ours(items, neighbors, side, repeat):
    cmd = [str(BINARY), "--model", str(MODEL), "--min-neighbors", str(neighbors), "--max-side", str(side),
           "--scale", repr(SCALE_FACTOR), "--repeat", str(repeat)]
    stdin = "\n".join(str(p) for p, _, _ in items) + "\n"
    res = subprocess.run(cmd, input=stdin, capture_output=True, text=True, check=True)
    lines = [json.loads(l) for l in res.stdout.splitlines() if l.strip()]
    assert len(lines) == len(items), res.stderr
    return [np.array([f[:4] for f in d["faces"]], np.float64).reshape(-1, 4) for d in lines], \
        [d["ms"] for d in lines]


def working_geometry(w, h, side):
    """Mirror of FaceDetector::detect's first steps: working size and minimum window."""
    longer = max(w, h)
    ww, wh = w, h
    if side > 0 and longer > side:
        s = side / longer
        ww, wh = max(1, math.floor(w * s + 0.5)), max(1, math.floor(h * s + 0.5))
    min_face = max(24, math.floor(0.08 * min(w, h) + 0.5))
    min_win = math.floor(min_face * (ww / w) + 0.5)
    return ww, wh, min_win


def run_opencv(items, neighbors, side, repeat):
    cc = cv2.CascadeClassifier(str(CASCADE_XML))
    assert not cc.empty()
    sf = float(np.float32(SCALE_FACTOR))
    boxes, times = [], []
    for _, gray, _ in items:
        h, w = gray.shape
        ww, wh, min_win = working_geometry(w, h, side)

        def once():
            work = gray if (ww, wh) == (w, h) else cv2.resize(gray, (ww, wh), interpolation=cv2.INTER_AREA)
            return cc.detectMultiScale(work, scaleFactor=sf, minNeighbors=neighbors, minSize=(min_win, min_win))

        if repeat > 1:
            once()
        t0 = time.perf_counter()
        for _ in range(repeat):
            r = once()
        times.append((time.perf_counter() - t0) * 1000 / repeat)
        r = np.array(r, np.float32).reshape(-1, 4)
        r[:, [0, 2]] *= np.float32(w) / np.float32(ww)  # same float32 mapping back as the C++ side
        r[:, [1, 3]] *= np.float32(h) / np.float32(wh)
        boxes.append(r.astype(np.float64))
    return boxes, times


# ------------------------------------------------------------------------------------------------
# Metrics

def iou(a, b):
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def hits(det, gt):
    if iou(det, gt) >= 0.3:
        return True
    # Boxes use pixel-edge coordinates (pixel i spans [i, i+1)), landmarks pixel centres.
    cx, cy = det[0] + det[2] / 2 - 0.5, det[1] + det[3] / 2 - 0.5
    inside = gt[0] <= cx <= gt[0] + gt[2] and gt[1] <= cy <= gt[1] + gt[3]
    ratio = math.sqrt(det[2] * det[3]) / math.sqrt(max(gt[2] * gt[3], 1e-9))
    return inside and 0.5 <= ratio <= 2.0


def score(items, boxes, times):
    found, fps, best = 0, 0, []
    for (_, _, gt), dets in zip(items, boxes):
        hit = [d for d in dets if hits(d, gt)]
        found += bool(hit)
        fps += len(dets) - len(hit)
        best.append(max(hit, key=lambda d: iou(d, gt)) if hit else None)
    n = len(items)
    return {"recall": found / n, "fp": fps / n, "ms": float(np.mean(times)), "best": best}


def same_output(a, b):
    """Share of images where the two detectors return the same boxes (to 0.01 px)."""
    same = 0
    for x, y in zip(a, b):
        if len(x) == len(y):
            xs, ys = sorted(map(tuple, np.round(x, 2))), sorted(map(tuple, np.round(y, 2)))
            same += xs == ys
    return same / len(a)


def box_stats(items, best, settings):
    """Landmark box relative to the detection box, over images with a hit."""
    rows = []
    for (_, _, gt), d in zip(items, best):
        if d is None:
            continue
        dcx, dcy = d[0] + d[2] / 2 - 0.5, d[1] + d[3] / 2 - 0.5
        gcx, gcy = gt[0] + gt[2] / 2, gt[1] + gt[3] / 2
        rows.append([(gcx - dcx) / d[2], (gcy - dcy) / d[2], gt[2] / d[2], gt[3] / d[2]])
    a = np.array(rows)
    names = ["center_offset_x", "center_offset_y", "width_ratio", "height_ratio"]
    return {
        "description": "Landmark bounding box (min/max of the 68 iBUG points) relative to the face "
                       "detector box, over detector hits on landmarks/train. Offsets are (landmark "
                       "box centre - detection box centre) / detection width; ratios are landmark "
                       "box width or height / detection width. Centres use pixel-centre coordinates "
                       "(detection box [x, x+w) has centre x + w/2 - 0.5).",
        "set": "train",
        "settings": settings,
        "count": int(len(a)),
        "mean": {k: float(v) for k, v in zip(names, a.mean(axis=0))},
        "std": {k: float(v) for k, v in zip(names, a.std(axis=0))},
    }


# ------------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", default="val,train,val640")
    ap.add_argument("--neighbors", default="2,3,4")
    ap.add_argument("--sides", default="160,240,320")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per image (after one warm-up)")
    ap.add_argument("--no-opencv", action="store_true")
    ap.add_argument("--no-stats", action="store_true", help="do not write detector_box_stats.json")
    args = ap.parse_args()
    cv2.setNumThreads(1)  # the WASM build is single-threaded; compare like with like
    build()

    sets = args.sets.split(",")
    neighbors = [int(v) for v in args.neighbors.split(",")]
    sides = [int(v) for v in args.sides.split(",")]
    print("| set | minNeighbors | maxInputSide | ours recall | ours FP/img | ours ms/img | "
          "OpenCV recall | OpenCV FP/img | OpenCV ms/img | identical |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for set_name in sets:
        items = prepare(set_name)
        for nb in neighbors:
            for side in sides:
                ob, ot = run_ours(items, nb, side, args.repeat)
                o = score(items, ob, ot)
                row = f"| {set_name} ({len(items)}) | {nb} | {side} | {o['recall']:.3f} | {o['fp']:.3f} | {o['ms']:.2f} |"
                if not args.no_opencv:
                    cb, ct = run_opencv(items, nb, side, args.repeat)
                    c = score(items, cb, ct)
                    row += f" {c['recall']:.3f} | {c['fp']:.3f} | {c['ms']:.2f} | {same_output(ob, cb):.3f} |"
                else:
                    row += " - | - | - | - |"
                print(row, flush=True)
                if set_name == "train" and nb == 3 and side == 320 and not args.no_stats:
                    settings = {"scaleFactor": SCALE_FACTOR, "minNeighbors": nb, "maxInputSide": side, "minSize": "auto"}
                    stats = box_stats(items, o["best"], settings)
                    STATS_OUT.write_text(json.dumps(stats, indent=2) + "\n")
                    print(f"wrote {STATS_OUT}: {json.dumps(stats['mean'])} std {json.dumps(stats['std'])}",
                          file=sys.stderr)


if __name__ == "__main__":
    main()
