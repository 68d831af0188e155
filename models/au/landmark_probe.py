#!/usr/bin/env python3
"""Can the 68 SDM landmarks measure the AUs the teacher misses? (issue 12's second, complementary
label source: "jaw sideways/forward, mouth-corner depression and lid opening are visible in the 68
points"). Measured on the synthetic one-AU ramps (.cache/au/synth/val: our tracker's landmarks on
renders whose AU weights are exact), before building anything on it.

    python3 models/au/landmark_probe.py          # needs .cache/au/synth/val (bash models/au/synth/build.sh, val part)

Each frame's landmarks are aligned (least-squares similarity, all 68 points) to the set's mean shape,
so head size, position and roll drop out. A ridge readout per AU (68 x 2 coordinates -> the AU's exact
weight) is fitted on five identities and scored on the sixth (leave one identity out), for two inputs:
the aligned shape itself ("absolute", what a single frame gives), and its change from the same
identity's neutral frames of that ramp ("neutral-referenced", what a calibrated user would give).
Score: the ramp bar's Pearson r between the set weight and the readout over the held-out frames of the
AU's own ramps, identities pooled (models/au/evaluate.py ramp_scores).
"""
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from aus import AU_NAMES  # noqa: E402

VAL = HERE.parents[1] / ".cache" / "au" / "synth" / "val"
RIDGE = (1e-7, 1e-6, 1e-5, 1e-4)  # per sample, relative to the features' scale (aligned shape of unit size)


def aligned(landmarks, iterations=3):
    """(N, 68, 2) -> (N, 68, 2) similarity-aligned to their own mean shape (generalised Procrustes)."""
    z = landmarks[..., 0] + 1j * landmarks[..., 1]
    z = z - z.mean(1, keepdims=True)
    ref = z[0] / np.linalg.norm(z[0])
    for _ in range(iterations):
        s = (np.conj(z) @ ref) / (np.abs(z) ** 2).sum(1)  # the complex scale-rotation taking each shape to ref
        z_aligned = z * s[:, None]
        ref = z_aligned.mean(0)
        ref /= np.linalg.norm(ref)
    return np.stack([z_aligned.real, z_aligned.imag], -1)


def pearson(a, b):
    a, b = a - a.mean(), b - b.mean()
    d = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / d) if d > 0 else 0.0


def leave_one_identity_out(features, labels, identity, ramp_au, weight, ridge):
    ok = ~np.isnan(features).any(1)
    r = []
    for k in range(len(AU_NAMES)):
        pred = np.full(len(features), np.nan)
        for held in np.unique(identity):
            fit, test = ok & (identity != held), ok & (identity == held)
            a = np.c_[features[fit], np.ones(fit.sum())]
            penalty = ridge * fit.sum() * np.eye(a.shape[1])
            penalty[-1, -1] = 0
            coef = np.linalg.solve(a.T @ a + penalty, a.T @ labels[fit, k])
            pred[test] = np.c_[features[test], np.ones(test.sum())] @ coef
        own = ok & (ramp_au == k)
        r.append(pearson(weight[own], pred[own]))
    return np.asarray(r)


def main():
    if not (VAL / "meta.npz").exists():
        raise SystemExit(f"{VAL / 'meta.npz'} is missing: build the synthetic val set first (models/au/synth/build.sh)")
    m = np.load(VAL / "meta.npz")
    identity, ramp_au, weight, labels = m["identity"], m["ramp_au"], m["ramp_weight"], m["labels"]
    shape = aligned(m["landmarks"].astype(np.float64)).reshape(len(identity), -1)
    change = np.full_like(shape, np.nan)
    for i in np.unique(identity):
        for k in range(len(AU_NAMES)):
            ramp = (identity == i) & (ramp_au == k)
            neutral = ramp & (weight == 0)
            if neutral.any():
                change[ramp] = shape[ramp] - shape[neutral].mean(0)
    print(f"{len(identity)} frames, {len(np.unique(identity))} identities")
    results = {}
    for ridge in RIDGE:
        for name, features in (("absolute", shape), ("neutral-referenced", change)):
            r = leave_one_identity_out(features, labels, identity, ramp_au, weight, ridge)
            results[(name, ridge)] = r
            print(f"ridge {ridge:g} {name:18s} mean r {r.mean():.3f}, r >= 0.8 on {(r >= 0.8).sum()} of 24")
    best = max(results, key=lambda key: results[key].mean())
    print(f"per AU, the best ({best[0]}, ridge {best[1]:g}):")
    for k, au in enumerate(AU_NAMES):
        print(f"  {au:18s} {results[best][k]:+.2f}")


if __name__ == "__main__":
    main()
