#!/usr/bin/env python3
"""How steady tracking is: the frame-to-frame landmark motion of each SDM model on five validation clips
(native tracker, models/au/tracker.py; mean point displacement / outer-eye distance, over consecutive
frames with a face): median and 25th percentile (the stillest frames) per clip.

    python3 models/tools/landmark_motion.py models/sdm68.bin [OTHER.bin ...]
"""
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "models" / "au"))
from landmarks import SHARED  # noqa: E402
from tracker import Tracker  # noqa: E402

CLIPS = ["pyfeat_testdata--single_face", "liveportrait_driving--d7", "spectre_mead--M024_level_2_surprised_010",
         "videoretalking_face--2", "liveportrait_driving--d10"]


def motion(model, clip):
    tracker, prev, out = Tracker(sdm=model), None, []
    cap = cv2.VideoCapture(str(SHARED / "videos" / f"{clip}.mp4"))
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        r = tracker.process(np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGBA)))
        if r is not None and prev is not None:
            L = r.landmarks
            out.append(np.linalg.norm(L - prev, axis=1).mean() / np.linalg.norm(L[45] - L[36]))
        prev = None if r is None else r.landmarks.copy()
    cap.release()
    return np.array(out)


def main():
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    for model in sys.argv[1:]:
        rows = [(c, motion(model, c)) for c in CLIPS]
        print(model)
        for c, d in rows:
            print(f"  {c}: {len(d)} frame pairs, median {np.median(d):.4f}, p25 {np.percentile(d, 25):.4f}")


if __name__ == "__main__":
    main()
