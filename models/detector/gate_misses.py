#!/usr/bin/env python3
"""Diagnostic (not part of the pipeline): why the faces the photo way misses are missed, and what a looser
gate would buy. Per set:

1. The faces no gated fit hits (evaluate_detector.photo_gated, as shipped), each fitted once more from its
   reference points themselves (hand labels, or the teacher's mesh mapped to the 68: the best start there is)
   with the acquire refits (train_sdm.acquire_fit): how many of those fits pass the gate, and their NME. A face
   that fails from its own points is lost by the SDM's stages or head, not by the detector's starts.
2. Looser gates, replayed: every gated fit of the photo way at the floor confidence (--floor), with its
   confidence and the best score of the plain pass's detections under it; faces missed and false positives
   when a fit is kept at confidence >= t, or at >= t only where that detection scores >= s (the shipped rule is
   t = the model's threshold, no s). Replayed from the floor's fits, so the counts at the shipped threshold can
   differ from the card's by a face or two (at a lower floor a start that passes early is kept instead of a
   later one).

    python3 models/detector/gate_misses.py [--sets lm_val,lm_val_dark,expr,utk,video] [--floor 0.3]

Measured 2026-12-25 (models/MODEL_CARD_detector.md, limitations).
"""
import argparse
import collections
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tools"), str(HERE.parent)]
import evaluate_detector as E  # noqa: E402
import native  # noqa: E402
from train_sdm import apply_sim, similarity  # noqa: E402

RULES = ((None, None), (0.8, None), (0.6, None), (0.5, None), (0.8, 0.8), (0.5, 0.8), (0.5, 0.9))


def best_score(dets, box):
    """The highest score of the detections that hit `box` (0 when none does)."""
    return max([d["score"] for d in dets if E.hits(d["box"], box)] or [0.0])


def photo_fits(det, gate, rgb, gray):
    """The plain pass's detections, and the photo way's gated fits: [(68-point box, shape, confidence, the best
    score of the plain pass's detections that hit the fit's box)]."""
    dets = det(rgb)
    fits = E.photo_gated(gate, det, rgb, gray, dets, collections.Counter())
    return dets, [(b, sh, c, best_score(dets, b)) for b, sh, c in fits]


def from_own_points(gate, gray, pts):
    """The acquire fit started at the reference points' similarity on the mean shape: (confidence, NME)."""
    start = apply_sim(similarity(gate.mean, pts.astype(np.float32)), gate.mean)
    shape, conf, _ = gate.acquire_fit(gate.model, gate.mean, gray, start)
    return float(conf), E.nme(shape, pts)


def kept(fit, t, s, threshold):
    _, _, conf, score = fit
    return conf >= (threshold if t is None else t) and (s is None or conf >= threshold or score >= s)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", default="lm_val,lm_val_dark,expr,utk,video")
    ap.add_argument("--floor", type=float, default=0.3, help="the lowest confidence replayed")
    args = ap.parse_args()
    det = E.OnnxDetector(str(E.MODEL), 0.25)
    gate = E.SdmGate()
    threshold = gate.threshold
    gate.threshold = args.floor
    names = args.sets.split(",")
    sets = E.build_sets(names)
    for name in names:
        items = sets[name]
        faces = sum(len(d["gts"]) for d in items)
        missed, own, scores, tally = 0, [], [], collections.Counter()
        for d in items:
            rgb = d["rgb"]
            gray = native.rgb_to_gray(rgb)
            dets, fits = photo_fits(det, gate, rgb, gray)
            for rule in RULES:
                chosen = [f[0] for f in fits if kept(f, *rule, threshold)]
                hit, fp, _ = E.score(chosen, d["gts"])
                tally[rule, "missed"] += len(hit) - sum(hit)
                tally[rule, "fp"] += fp
            shipped = [f[0] for f in fits if kept(f, None, None, threshold)]
            hit, _, _ = E.score(shipped, d["gts"])
            for g, h in enumerate(hit):
                if not h:
                    missed += 1
                    scores.append(best_score(dets, d["gts"][g]))
                    if d.get("pts") is not None:
                        own.append(from_own_points(gate, gray, np.asarray(d["pts"][g])))
        passing = [e for c, e in own if c >= threshold]
        print(f"\n{name}: {len(items)} images, {faces} faces, {missed} missed by the photo way (replayed at floor {args.floor})")
        if scores:
            print(f"  the plain pass's best detection score on them: median {np.median(scores):.2f}, "
                  f"{sum(x >= 0.8 for x in scores)} of {len(scores)} at >= 0.8")
        if own:
            print(f"  fitted from their own reference points: {len(passing)} of {len(own)} pass the gate ({threshold:.2f}); "
                  f"NME median {np.median([e for _, e in own]):.3f}; confidence median {np.median([c for c, _ in own]):.3f}")
        for t, s in RULES:
            rule = f"confidence >= {threshold if t is None else t:.2f}" + ("" if s is None else f" where the detection scores >= {s}")
            print(f"  {rule:55s} missed {tally[(t, s), 'missed']:3d}  false positives {tally[(t, s), 'fp']:3d} "
                  f"({tally[(t, s), 'fp'] / max(1, len(items)):.4f}/image)")


if __name__ == "__main__":
    main()
