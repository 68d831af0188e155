#!/usr/bin/env python3
"""Test vectors for tests/face-detector.test.js: the Python twin's detections (detector_runtime.py) on
LCG-noise frames with a face from the npm-shipped demo photos pasted in; the JS module must agree.

    python3 models/detector/make_testvectors.py      # -> models/face_detector.testvectors.json
"""
import base64
import json
import sys
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import ROOT, read_rgb  # noqa: E402
from detector_runtime import OnnxDetector, acquire_starts, acquire_starts_owned, mirrored_start, refined_starts_owned, with_upright  # noqa: E402


def lcg_frame(seed, w, h):
    s = seed & 0xFFFFFFFF
    out = np.empty(w * h * 4, np.uint8)
    for i in range(out.size):
        s = (s * 1664525 + 1013904223) & 0xFFFFFFFF
        out[i] = 255 if (i & 3) == 3 else int(s / 4294967296 * 256)
    # the JS loop draws a value for every byte, alpha included
    return out.reshape(h, w, 4)[..., :3].copy()


def main():
    ref = json.loads((HERE / "sample_faces.json").read_text())
    det = OnnxDetector(ROOT / "models" / "face_detector.onnx")
    cases = []
    for k, (rel, im) in enumerate(list(ref["images"].items())[:4]):
        f = im["faces"][0]
        x, y, w, h = f["box"]
        cx, cy = int(round(x - 0.5 * w)), int(round(y - 0.6 * h))
        cw, ch = int(round(2 * w)), int(round(2.2 * h))
        rgb = read_rgb(ROOT / rel)
        cx, cy = max(0, cx), max(0, cy)
        face = rgb[cy:cy + ch, cx:cx + cw]
        face = cv2.resize(face, (150, int(round(150 * face.shape[0] / face.shape[1]))), interpolation=cv2.INTER_AREA)
        W, H = 640, 480
        frame = lcg_frame(k + 11, W, H)
        at = (40 + 130 * k, 60 + 40 * k)
        face = face[:H - at[1], :W - at[0]]
        scale_ok = face.shape[0] + at[1] <= H and face.shape[1] + at[0] <= W
        if not scale_ok:
            continue
        frame[at[1]:at[1] + face.shape[0], at[0]:at[0] + face.shape[1]] = face
        dets = det(frame)
        # the crop as PNG, so both sides see the same pixels (JPEG decoders differ by a few levels)
        ok, png = cv2.imencode(".png", np.ascontiguousarray(face[..., ::-1]))
        cases.append({"photo": rel, "crop": [cx, cy, int(face.shape[1]), int(face.shape[0])], "width": W, "height": H,
                      "png": base64.b64encode(png.tobytes()).decode(),
                      "seed": k + 11, "at": list(at),
                      "python": [{"box": [round(float(v), 2) for v in d["box"]], "score": round(d["score"], 4),
                                  "roll": round(d["roll"], 4), "refined": bool(d["refined"])} for d in dets]})
        print(rel, cases[-1]["python"][:1])
    (ROOT / "models" / "face_detector.testvectors.json").write_text(json.dumps(
        {"description": "Python twin detections (models/detector/make_testvectors.py)", "cases": cases,
         "starts": starts_cases(), "mirrored": mirrored_cases()}, indent=1))


def mirrored_cases():
    """68-point shapes (an ellipse of points, rolled, with the eye corners where iBUG puts them) and the
    start mirrored_start() makes of them on a frame `width` wide: the JS mirroredStart() must agree."""
    out = []
    for k, (roll, width) in enumerate([(0.0, 640), (0.4, 320), (-0.7, 1280)]):
        t = np.linspace(0, 2 * np.pi, 68, endpoint=False)
        pts = np.stack([60 * np.cos(t), 75 * np.sin(t)], 1)
        pts[36], pts[45] = (-40, -20), (40, -20)          # outer eye corners: the face's upright frame
        c, s = np.cos(roll), np.sin(roll)
        pts = pts @ np.array([[c, s], [-s, c]]) + (200 + 30 * k, 150 + 10 * k)
        up, r = mirrored_start(pts, width)
        out.append({"width": width, "landmarks": [round(float(v), 4) for v in pts.reshape(-1)],
                    "python": {"upright": [round(v, 5) for v in up], "roll": round(r, 6)}})
    return out


def starts_cases():
    """Detection lists and the SDM starts acquire_starts() makes of them: the JS acquireStarts() must
    make the same (scores across ACQUIRE_MIN_SCORE and ROLL_SWEEP_MIN_SCORE, refined or not, rolled)."""
    def det(box, score, roll, refined=False):
        d = with_upright({"box": box, "score": score, "roll": roll, "level": 0})
        if refined:
            first = {"box": [box[0] + 3.5, box[1] - 2.25, box[2] * 1.1, box[3] * 1.05], "roll": roll - 0.2}
            d = dict(d, refined=True, roll=roll + 0.05, upright=[box[0] + 1, box[1] + 2, box[2] * 0.9, box[2] * 0.9],
                     first=first)
        return d
    lists = [
        [det([100, 80, 120, 130], 0.92, 0.1, refined=True), det([400, 200, 60, 64], 0.41, -0.3)],
        [det([10, 20, 200, 190], 0.45, 0.7), det([300, 20, 50, 55], 0.35, 0.0), det([350, 300, 40, 40], 0.2, 0.0)],
        [det([50, 50, 80, 80], 0.28, 0.0)],
        [det([220, 140, 90, 95], 0.66, -0.78, refined=True)] + [det([40 * k, 10, 30, 30], 0.31 + 0.01 * k, 0.0) for k in range(6)],
    ]
    def starts(owned):
        return [{"upright": [round(float(v), 6) for v in up], "roll": round(float(r), 6)} for (up, r), _ in owned]
    # python: acquire_starts(); no_sweeps: without the sweeps (a deferred refinement's first try);
    # refined: refined_starts_owned() of the best detection as if it were the refined one, and the others
    return [{"detections": ds, "python": starts(acquire_starts_owned(ds)), "no_sweeps": starts(acquire_starts_owned(ds, sweeps=False)),
             "refined": starts(refined_starts_owned(ds[0], ds[1:]))} for ds in lists]


if __name__ == "__main__":
    main()
