#!/usr/bin/env python3
"""Map from MediaPipe's 478 mesh points to the iBUG 68 points (so the detector learns the 68-point
landmark box that `fitBox(..., { prior: 'landmarks' })` expects, also where there are no hand labels).

Each of the 68 points = one mesh vertex (the one nearest on average over landmarks/train, in a face
frame) + a mean offset in that face frame (origin: mid-eyes, x along the eye line, unit: eye distance).

    python3 models/detector/mp68.py      # fits on landmarks/train teacher labels, checks on landmarks/val
"""
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load_labels  # noqa: E402

MAP_PATH = Path(__file__).resolve().parent / "mp_to_68.json"
MP_EYE_R = [33, 133]   # subject's right eye corners (image left)
MP_EYE_L = [362, 263]


def frame(mp):
    er = mp[MP_EYE_R].mean(0)
    el = mp[MP_EYE_L].mean(0)
    o = (er + el) / 2
    d = el - er
    s = np.linalg.norm(d) + 1e-6
    ux = d / s
    uy = np.array([-ux[1], ux[0]])
    return o, ux, uy, s


def to_local(pts, mp):
    o, ux, uy, s = frame(mp)
    q = pts - o
    return np.stack([q @ ux, q @ uy], -1) / s


def to_image(loc, mp):
    o, ux, uy, s = frame(mp)
    return o + (loc[..., :1] * ux + loc[..., 1:2] * uy) * s


_MAP = None


def mp_to_68(mp):
    global _MAP
    if _MAP is None:
        m = json.loads(MAP_PATH.read_text())
        _MAP = (np.array(m["vertex"]), np.array(m["offset"], np.float32))
    idx, off = _MAP
    loc = to_local(mp[idx], mp) + off
    return to_image(loc, mp).astype(np.float32)


def pick_face(faces, pts68):
    """The teacher face that overlaps the hand-labelled one (AFW crops can show a second face)."""
    if not faces:
        return None
    c = pts68.mean(0)
    return min(faces, key=lambda f: np.linalg.norm(f.mean(0) - c))


def box(p):
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def main():
    items = load_labels("lm_train")
    pairs = [(pick_face(it["teacher"], it["pts68"]), it["pts68"]) for it in items]
    pairs = [(m, p) for m, p in pairs if m is not None]
    M = np.stack([to_local(m, m) for m, _ in pairs])       # N,478,2
    P = np.stack([to_local(p, m) for m, p in pairs])       # N,68,2
    vert, off = [], []
    for k in range(68):
        d = np.linalg.norm(M - P[:, k:k + 1], axis=-1).mean(0)
        j = int(d.argmin())
        vert.append(j)
        off.append((P[:, k] - M[:, j]).mean(0).tolist())
    MAP_PATH.write_text(json.dumps({"description": __doc__.split("\n")[1].strip(), "fit_on": "landmarks/train",
                                    "vertex": vert, "offset": off}, indent=0))
    global _MAP
    _MAP = None
    for name in ("lm_train", "lm_val"):
        items = load_labels(name)
        errs, berr = [], []
        for it in items:
            m = pick_face(it["teacher"], it["pts68"])
            if m is None:
                continue
            p = mp_to_68(m)
            g = it["pts68"]
            iod = np.linalg.norm(g[36] - g[45])
            errs.append(np.linalg.norm(p - g, axis=1).mean() / iod)
            b, gb = box(p), box(g)
            berr.append(np.abs(b - gb).mean() / (gb[2] - gb[0]))
        print(f"{name}: {len(errs)} faces, mapped-68 NME (outer eyes) {np.mean(errs):.4f}, "
              f"box side error {np.mean(berr):.4f} of the box width")


if __name__ == "__main__":
    main()
