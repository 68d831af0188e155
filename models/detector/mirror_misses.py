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
import collections
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tools"), str(HERE.parent)]
import evaluate_detector as E  # noqa: E402
import detector_runtime as R  # noqa: E402
import native  # noqa: E402
from landmarks import MIRROR  # noqa: E402


def photo_way(det, gate, rgb, gray):
    """The gated fits of the pipeline's first frame, up to the mirrored try (evaluate_detector.photo_gated)."""
    return E.photo_gated(gate, det, rgb, gray, det(rgb), collections.Counter(), mirror=False)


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
                s2 = shape[MIRROR].copy()
                s2[:, 0] = W - 1 - s2[:, 0]
                back.append((E.box68(s2), shape, s2, conf))
            hit, fp, _ = E.score([b for b, _, _, _ in back], gts)
            missed, rescued, new_fp = missed + len(gts), rescued + sum(hit), new_fp + fp
            for _, shape, s2, conf in back:
                if d.get("pts") and gts:
                    print(f"  {name}: a mirrored fit, NME {min(E.nme(s2, p) for p in d['pts']):.4f}, confidence {conf:.3f}")
                again = E.gate_starts(gate, gray, W, H, [(R.mirrored_start(shape, W), 0)], prior=0)
                refit += sum(E.score([b for b, _, _ in again], gts)[0]) if gts else 0
        print(f"{name}: nothing acquired on {missed} faces; the mirrored frame acquires {rescued} (new false positives "
              f"{new_fp}); refitting the original from those fits passes the gate on {refit}", flush=True)


if __name__ == "__main__":
    main()
