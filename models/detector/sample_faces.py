#!/usr/bin/env python3
"""Reference faces for tests/face-detector.test.js on the npm-shipped photos
node_modules/@vladmandic/face-api/demo/sample1..6.jpg (MIT): MediaPipe's Face Landmarker (Apache-2.0) run
on overlapping 640 px tiles (its detector misses faces that are small in the whole 1920 px photo), mesh
mapped to the 68 points; duplicates merged. Writes models/detector/sample_faces.json (68-point boxes and
eye centres), which the test uses as ground truth so a fresh clone needs no ../shared.

    python3 models/detector/sample_faces.py
"""
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import ROOT, read_rgb  # noqa: E402
from mp68 import mp_to_68  # noqa: E402
from teacher_labels import MP  # noqa: E402


def main():
    mp = MP(num_faces=10)
    out = {"description": __doc__.strip().split("\n\n")[0], "images": {}}
    for n in range(1, 7):
        rel = f"node_modules/@vladmandic/face-api/demo/sample{n}.jpg"
        rgb = read_rgb(ROOT / rel)
        h, w = rgb.shape[:2]
        faces = []
        for tile in (640, 960):
            step = tile // 2
            for y in range(0, max(1, h - tile + step), step):
                for x in range(0, max(1, w - tile + step), step):
                    crop = np.ascontiguousarray(rgb[y:y + tile, x:x + tile])
                    for f in mp(crop):
                        p = mp_to_68(f) + np.array([x, y], np.float32)
                        c = p.mean(0)
                        size = np.ptp(p[:, 1])
                        if any(np.linalg.norm(c - q.mean(0)) < 0.3 * size for q in faces):
                            continue
                        # faces cut by the tile border are unreliable: keep only those well inside it
                        b0, b1 = p.min(0) - [x, y], p.max(0) - [x, y]
                        if b0.min() < 4 or b1[0] > min(tile, w - x) - 4 or b1[1] > min(tile, h - y) - 4:
                            continue
                        faces.append(p)
        out["images"][rel] = {"width": w, "height": h, "faces": [
            {"box": [round(float(v), 1) for v in (p[:, 0].min(), p[:, 1].min(), np.ptp(p[:, 0]), np.ptp(p[:, 1]))],
             "eyes": [[round(float(v), 1) for v in p[36:42].mean(0)], [round(float(v), 1) for v in p[42:48].mean(0)]]}
            for p in faces]}
        print(rel, len(faces))
    (HERE / "sample_faces.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
