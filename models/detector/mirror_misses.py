#!/usr/bin/env python3
"""Diagnostic (not part of the pipeline): the faces the photo way acquires nothing on, fitted again on
the mirrored frame. Prints, per set, how many of those faces the mirrored frame acquires (its fit
mapped back), the false positives that adds, and how many of those fits, used as a start on the
original frame, pass the SDM gate there; with hand labels, each mirrored fit's NME.

    python3 models/detector/mirror_misses.py [--sets lm_val,lm_val_rot,lm_val_small,lm_val_dark,expr,utk,video]

Measured 2026-12-24 (models/MODEL_CARD_detector.md, limitations): the SDM and its confidence head treat
a face and its mirror image differently.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tools"), str(HERE.parent)]
import evaluate_detector as E  # noqa: E402
import detector_runtime as R  # noqa: E402
import native  # noqa: E402

# 68-point index of each point's mirror image (jaw, brows and nostrils reversed, eyes and mouth swapped)
MIRROR68 = np.array([16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17,
                     27, 28, 29, 30, 35, 34, 33, 32, 31, 45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40,
                     54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55, 64, 63, 62, 61, 60, 67, 66, 65])


def photo_way(det, gate, rgb, gray):
    """The gated fits of the pipeline's first frame: plain pass, then the zoomed-out one if unsure."""
    counts = {"refine_runs": 0}
    gated = E.gate_detections(gate, det, rgb, gray, det(rgb), counts)
    sure = max((c for _, _, c in gated), default=-1.0)
    if sure < R.CONFIDENT_FIT:
        zoomed = E.gate_detections(gate, det, rgb, gray, det(rgb, zoom_out=R.ZOOM_OUT), counts)
        if zoomed and max(c for _, _, c in zoomed) > sure:
            gated = zoomed
    return gated


def upright_start(shape):
    """A fit as an acquire start: its upright 68-point box and eye-line roll."""
    v = shape[45] - shape[36]
    roll = float(np.arctan2(v[1], v[0]))
    c, s = np.cos(roll), np.sin(roll)
    ctr = shape.mean(0)
    u = (shape - ctr) @ np.array([[c, -s], [s, c]])          # rotated by -roll
    (x0, y0), (x1, y1) = u.min(0), u.max(0)
    cx, cy = ctr + np.array([[c, -s], [s, c]]) @ np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    return [cx - (x1 - x0) / 2, cy - (y1 - y0) / 2, x1 - x0, y1 - y0], roll


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default="lm_val,lm_val_rot,lm_val_small,lm_val_dark,expr,utk,video")
    names = ap.parse_args().sets.split(",")
    det, gate = R.OnnxDetector(E.MODEL), E.SdmGate()
    sets = E.build_sets(names)
    for name in names:
        missed = rescued = new_fp = refit = 0
        for d in sets[name]:
            rgb, gts = d["rgb"], d["gts"]
            gray = native.rgb_to_gray(rgb)
            H, W = rgb.shape[:2]
            if photo_way(det, gate, rgb, gray):
                continue                       # something acquired: the pipeline stops there
            m = np.ascontiguousarray(rgb[:, ::-1])
            back = []
            for _, shape, conf in photo_way(det, gate, m, native.rgb_to_gray(m)):
                s2 = shape[MIRROR68].copy()
                s2[:, 0] = W - 1 - s2[:, 0]
                back.append((E.box68(s2), s2, conf))
            hit, fp, _ = E.score([b for b, _, _ in back], gts)
            missed, rescued, new_fp = missed + len(gts), rescued + sum(hit), new_fp + fp
            for _, s2, conf in back:
                if d.get("pts") and gts:
                    print(f"  {name}: a mirrored fit, NME {min(E.nme(s2, p) for p in d['pts']):.4f}, confidence {conf:.3f}")
                up, roll = upright_start(s2)
                again = E.gate_starts(gate, gray, W, H, [((up, roll), 0)], prior=0)
                refit += sum(E.score([b for b, _, _ in again], gts)[0]) if gts else 0
        print(f"{name}: nothing acquired on {missed} faces; the mirrored frame acquires {rescued} (new false positives "
              f"{new_fp}); refitting the original from those fits passes the gate on {refit}", flush=True)


if __name__ == "__main__":
    main()
