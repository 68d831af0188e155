"""Reading the 300-W style landmark sets (iBUG 68 points) and the 68-point mirror permutation."""
from pathlib import Path

import numpy as np
from PIL import Image

from native import rgb_to_gray

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"


def mirror_permutation():
    """Index map so that mirrored[i] = original[perm[i]] after x -> width-1-x."""
    p = list(range(68))
    pairs = [(i, 16 - i) for i in range(17)]
    pairs += [(17 + i, 26 - i) for i in range(5)]
    pairs += [(31 + i, 35 - i) for i in range(5)]
    pairs += list(zip([36, 37, 38, 39, 40, 41], [45, 44, 43, 42, 47, 46]))
    pairs += [(48 + i, 54 - i) for i in range(7)]
    pairs += [(55 + i, 59 - i) for i in range(5)]
    pairs += [(60 + i, 64 - i) for i in range(5)]
    pairs += [(65 + i, 67 - i) for i in range(3)]
    for a, b in pairs:
        p[a], p[b] = b, a
    return np.array(p)


MIRROR = mirror_permutation()


def read_pts(path):
    lines = Path(path).read_text().split("\n")
    start = lines.index("{") + 1
    pts = [list(map(float, l.split())) for l in lines[start:start + 68]]
    return np.array(pts, np.float32) - 1.0  # iBUG files are 1-indexed


def load_set(name, limit=None, colour=False):
    """Returns (grays, shapes, names) of landmarks/<name>; grays are uint8 HxW. With `colour`, also
    the RGB images (uint8 HxWx3) as a fourth list."""
    folder = SHARED / "landmarks" / name
    if not folder.is_dir():
        raise SystemExit(f"{folder} not found: the training data lives in ../shared/data")
    files = sorted(folder.glob("*.pts"))[:limit]
    grays, shapes, names, rgbs = [], [], [], []
    for f in files:
        img = f.with_suffix(".jpg")
        if not img.exists():
            img = f.with_suffix(".png")
        rgb = np.asarray(Image.open(img).convert("RGB"))
        grays.append(np.ascontiguousarray(rgb_to_gray(rgb)))
        if colour:
            rgbs.append(rgb)
        shapes.append(read_pts(f))
        names.append(f.stem)
    return (grays, shapes, names, rgbs) if colour else (grays, shapes, names)


def mirrored(gray, shape):
    w = gray.shape[1]
    m = shape[MIRROR].copy()
    m[:, 0] = w - 1 - m[:, 0]
    return np.ascontiguousarray(gray[:, ::-1]), m


def nme_outer_eye(pred, gt):
    """Mean point error / outer-eye-corner distance (iBUG 37 and 46, 1-indexed)."""
    d = np.linalg.norm(gt[36] - gt[45])
    return float(np.mean(np.linalg.norm(pred - gt, axis=1)) / d)
