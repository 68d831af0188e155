"""Shared paths, set listing and splits for the detector scripts (models/detector/*.py)."""
import hashlib
import math
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"
DATA = SHARED
TEACHER = SHARED / "teacher" / "face_landmarker.task"
CACHE = Path("/tmp/aumotion_detector")

# Video clips held out for evaluation (split by clip: no frame of these is trained on).
VIDEO_EVAL_CLIPS = [
    "liveportrait_driving--d9", "liveportrait_source--s32", "pyfeat_testdata--face_noface",
    "pyfeat_testdata--no_face", "spectre_lrs3--00002", "spectre_mead--W040_level_3_happy_029",
    "videoretalking_face--3", "fomm_demo_old--08",
]


def load_labels(name):
    """The teacher labels of one set (`teacher_labels.py`'s cache): a list of dicts with id, path, split, teacher, ..."""
    import pickle
    path = CACHE / "labels" / f"{name}.pkl"
    if not path.exists():
        raise SystemExit(f"{path} not found: run python3 models/detector/teacher_labels.py first")
    with open(path, "rb") as f:
        return pickle.load(f)


def is_eval(name, frac=5):
    """Deterministic evaluation split for the face sets: 1 in `frac` file names (by MD5) is held out."""
    return int(hashlib.md5(name.encode()).hexdigest()[:8], 16) % frac == 0


def read_pts(path):
    lines = Path(path).read_text().split("\n")
    start = lines.index("{") + 1
    return np.array([list(map(float, l.split())) for l in lines[start:start + 68]], np.float32) - 1.0


def read_rgb(path):
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def list_set(name, video_step=4):
    """Yields dicts {id, path, rgb, (pts68), (split)} for one source set."""
    if name in ("lm_train", "lm_val"):
        folder = SHARED / "landmarks" / ("train" if name == "lm_train" else "val")
        for p in sorted(folder.glob("*.jpg")):
            yield dict(id=p.name, path=str(p), rgb=read_rgb(p), pts68=read_pts(p.with_suffix(".pts")),
                       split="eval" if name == "lm_val" else "train")
    elif name in ("utk", "expr"):
        folder = SHARED / "faces" / ("utkface" if name == "utk" else "expressions")
        for p in sorted(folder.glob("*.jpg")):
            rgb = read_rgb(p)
            if rgb is None:
                continue
            yield dict(id=p.name, path=str(p), rgb=rgb, split="eval" if is_eval(p.name) else "train")
    elif name == "video":
        for clip in sorted((SHARED / "videos").glob("*.mp4")):
            ev = clip.stem in VIDEO_EVAL_CLIPS
            cap = cv2.VideoCapture(str(clip))
            i = 0
            while True:
                ok, bgr = cap.read()
                if not ok:
                    break
                if i % video_step == 0:
                    yield dict(id=f"{clip.stem}#{i}", path=str(clip), frame=i,
                               rgb=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), split="eval" if ev else "train")
                i += 1
            cap.release()
    else:
        raise ValueError(name)


def tight_crop(rgb, pts):
    """Landmark box + 5 % left/right/bottom, top at the brows (forehead cut)."""
    x0, y0 = pts.min(0)
    x1, y1 = pts.max(0)
    w, h = x1 - x0, y1 - y0
    a, b = int(round(x0 - 0.05 * w)), int(round(y0))
    c, d = int(round(x1 + 0.05 * w)), int(round(y1 + 0.05 * h))
    H, W = rgb.shape[:2]
    a, b, c, d = max(0, a), max(0, b), min(W, c), min(H, d)
    return rgb[b:d, a:c].copy(), pts - np.array([a, b], np.float32)


def rolled_copy(rgb, pts, degrees):
    """The photo rolled by `degrees` (OpenCV's sense: counter-clockwise on screen) about its centre, on a
    square canvas that keeps every pixel (the rest filled with the photo's mean colour), and its points."""
    h, w = rgb.shape[:2]
    side = int(math.ceil(max(h, w) * 1.42))
    M = cv2.getRotationMatrix2D((w / 2, h / 2), degrees, 1.0)
    M[:, 2] += [(side - w) / 2, (side - h) / 2]
    fill = [int(v) for v in rgb.reshape(-1, 3).mean(0)]
    img = cv2.warpAffine(rgb, M, (side, side), flags=cv2.INTER_LINEAR, borderValue=fill)
    return img, (pts @ M[:, :2].T + M[:, 2]).astype(np.float32)
