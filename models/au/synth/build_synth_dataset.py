#!/usr/bin/env python3
"""Passes the synthetic renders (render_synth.js) through the real pipeline: the native build of the
runtime's tracker (detector -> SDM) on every JPEG, then the runtime's aligned crop of our own
landmarks, so the CNN trains on the crops it will see at run time, not on ideal crops.

    python3 models/au/synth/build_synth_dataset.py --set train   # .cache/au/synth/train/{crops.npy, meta.npz}
    python3 models/au/synth/build_synth_dataset.py --set val
    python3 models/au/synth/build_synth_dataset.py --set train --append   # only renders added since (render_synth --start)

Each render is tracked like a photo (tracker reset, detector, SDM). Where the Viola-Jones detector
finds no face (about half of these renders: dark skin in dim light, turned heads, small faces), the
SDM starts instead from a landmark box placed on the drawn eyes (the median box of our real-face
landmarks relative to the eye centres: centre 0.67 IOD below them, 2.2 IOD square), which is how a
tracked video frame starts from the previous frame's landmarks; `init` records which. A render is
kept when the fitted eye centres (landmarks 36-41, 42-47) lie within 0.35 of the drawn inter-ocular
distance of the drawn eyes: a fit on the background, or one that swapped the eyes, is dropped and
counted. Labels are the exact AU weights the renderer set.

meta.npz: labels (N,24) f32, ramp_au (N,) i32 (-1 for train), ramp_weight (N,) f32, identity (N,)
i32, frame (N,) i32, sample (N,) i32 (row of samples.jsonl), landmarks (N,68,2) f32, confidence (N,) f32,
init (N,) i8 (0 detector, 1 eye box).
"""
import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1] / "tools"))
ROOT = HERE.parents[2]
OUT = ROOT / ".cache" / "au" / "synth"
CROP = 128
EYE_TOLERANCE = 0.35  # of the drawn inter-ocular distance
LANDMARK_BOX_BELOW_EYES, LANDMARK_BOX_SIDE = 0.67, 2.2  # median landmark box of our real faces, in IOD
INIT_DETECTOR, INIT_EYES = 0, 1

_W = {}


def _init(sdm, core):
    import os
    os.environ["AUMOTION_NATIVE_LIB"] = core  # before tracker imports native, which loads it
    from tracker import Tracker, OPT_DET_MAX_SIDE
    t = Tracker(sdm=sdm)
    t.set_option(OPT_DET_MAX_SIDE, 320)  # the runtime's webcam default
    _W["tracker"] = t


def _track(job):
    """(image path, drawn eyes) -> (crop, landmarks, confidence) or the reason it was dropped."""
    import native
    from PIL import Image
    path, eyes = job
    rgba = np.asarray(Image.open(path).convert("RGBA"))
    tracker = _W["tracker"]
    tracker.reset()
    drawn = np.asarray(eyes, np.float32)  # [subject's left eye (image right), right eye]
    iod = max(float(np.linalg.norm(drawn[0] - drawn[1])), 1.0)
    r, init = tracker.process(rgba), INIT_DETECTOR
    if r is None:
        centre = drawn.mean(0) + np.float32([0, LANDMARK_BOX_BELOW_EYES * iod])
        side = LANDMARK_BOX_SIDE * iod
        r, init = tracker.fit_box(rgba, [centre[0] - side / 2, centre[1] - side / 2, side, side]), INIT_EYES
        if r is None:
            return "no_fit"
    found = np.stack([r.landmarks[42:48].mean(0), r.landmarks[36:42].mean(0)])
    if np.linalg.norm(found - drawn, axis=1).max() > EYE_TOLERANCE * iod:
        return "wrong_fit"
    return native.crop_face(rgba, r.landmarks, CROP), r.landmarks, r.confidence, init


def track_renders(d, samples, sdm, core, workers=2):
    """_track's result for each render of samples (d/images/<i>.jpg), on a pool of native trackers."""
    jobs = [(str(d / "images" / f"{s['i']:06d}.jpg"), s["eyes"]) for s in samples]
    with mp.get_context("spawn").Pool(workers, initializer=_init, initargs=(sdm, core)) as pool:
        return pool.map(_track, jobs, chunksize=64)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", choices=("train", "val"), default="train")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--append", action="store_true", help="track only the renders added since the last build and append them")
    ap.add_argument("--sdm", default=None, help="SDM model file, tracked with today's core (default: the model and "
                    "core the shipped set was built with, tracker.DATASET_SDM_REVISION)")
    args = ap.parse_args()
    from tracker import dataset_tracker
    sdm, core = dataset_tracker(args.sdm)
    d = OUT / args.set
    samples = [json.loads(line) for line in (d / "samples.jsonl").read_text().splitlines() if line]
    # --append: every render is tracked on its own (tracker reset, no state between them), so tracking
    # only the renders after the ones already built and concatenating gives the same files as a full
    # rebuild (checked: 28,000 renders built in one go equal 18,000 + 10,000 appended, byte for byte).
    if args.append and not all((d / f).exists() for f in ("build_log.json", "crops.npy", "meta.npz")):
        raise SystemExit(f"--append: no built set in {d} to append to (build it once without --append)")
    before = json.loads((d / "build_log.json").read_text()) if args.append else None
    first = before["renders"] if before else 0
    if first > len(samples):
        raise SystemExit(f"--append: the built set covers {first} renders, samples.jsonl has {len(samples)}")
    t0 = time.time()
    results = [None] * first + track_renders(d, samples[first:], sdm, core, args.workers)
    kept = [k for k in range(first, len(samples)) if not isinstance(results[k], str)]
    drops = dict(before["dropped"]) if before else {}
    for r in results[first:]:
        if isinstance(r, str):
            drops[r] = drops.get(r, 0) + 1
    crops = np.stack([results[k][0] for k in kept]) if kept else np.zeros((0, CROP, CROP, 3), np.uint8)
    col = lambda key, dtype, default=0: np.asarray([samples[k].get(key, default) for k in kept], dtype)  # noqa: E731
    meta = dict(labels=np.asarray([samples[k]["labels"] for k in kept], np.float32).reshape(-1, 24),
                ramp_au=col("ramp_au", np.int32, -1), ramp_weight=col("ramp_weight", np.float32),
                identity=col("identity", np.int32), frame=col("frame", np.int32, -1), sample=np.asarray(kept, np.int32),
                landmarks=np.asarray([results[k][1] for k in kept], np.float32).reshape(-1, 68, 2),
                confidence=np.asarray([results[k][2] for k in kept], np.float32),
                init=np.asarray([results[k][3] for k in kept], np.int8))
    by_init = [sum(1 for k in kept if results[k][3] == v) for v in (INIT_DETECTOR, INIT_EYES)]
    if before:
        old = np.load(d / "meta.npz")
        meta = {key: np.concatenate([old[key], meta[key]]) for key in meta}
        crops = np.concatenate([np.load(d / "crops.npy"), crops])
        by_init = [before["kept_detector"] + by_init[0], before["kept_eye_box"] + by_init[1]]
    np.save(d / "crops.npy", crops)
    np.savez(d / "meta.npz", **meta)
    log = {"set": args.set, "renders": len(samples), "kept": len(crops), "kept_detector": by_init[0], "kept_eye_box": by_init[1],
           "dropped": drops, "seconds": round(time.time() - t0 + (before["seconds"] if before else 0), 1)}
    (d / "build_log.json").write_text(json.dumps(log, indent=1) + "\n")
    print(json.dumps(log))


if __name__ == "__main__":
    main()
