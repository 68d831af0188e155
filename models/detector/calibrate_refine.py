#!/usr/bin/env python3
"""Re-measures the box prior of the detector's refined (upright) box against the 68-point landmark box
on landmarks/train (every 7th image, half of them rolled by +-30/45 deg): mean centre offset (in the
face frame, box sides) and size ratio. Prints the CAL tuple for detector_runtime.py / faceDetector.js.

    python3 models/detector/calibrate_refine.py [model.onnx]
"""
import math
import sys
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import detector_runtime as R  # noqa: E402
from common import ROOT, load_labels, read_rgb  # noqa: E402


def rolled(rgb, p, ang):
    h, w = rgb.shape[:2]
    side = int(math.ceil(max(h, w) * 1.42))
    M = cv2.getRotationMatrix2D((w / 2, h / 2), ang, 1.0)
    M[:, 2] += [(side - w) / 2, (side - h) / 2]
    img = cv2.warpAffine(rgb, M, (side, side), borderValue=[int(v) for v in rgb.reshape(-1, 3).mean(0)])
    return img, (p @ M[:, :2].T + M[:, 2]).astype(np.float32)


def main():
    model = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "models" / "face_detector.onnx")
    R.CAL = (0.0, 0.0, 1.0, 1.0)
    det = R.OnnxDetector(model)
    items = load_labels("lm_train")[::7]
    rows = []
    for k, it in enumerate(items):
        rgb, p = read_rgb(it["path"]), it["pts68"]
        if k % 2:
            rgb, p = rolled(rgb, p, [30, -30, 45, -45][(k // 2) % 4])
        er, el = p[36:42].mean(0), p[42:48].mean(0)
        roll = math.atan2(el[1] - er[1], el[0] - er[0])
        gx0, gy0 = p.min(0)
        c0 = p.mean(0)
        # GT upright box: the points de-rotated by the true roll about their mean
        Rm = np.array([[math.cos(-roll), -math.sin(-roll)], [math.sin(-roll), math.cos(-roll)]])
        q = (p - c0) @ Rm.T
        gw, gh = np.ptp(q[:, 0]), np.ptp(q[:, 1])
        gc = c0 + np.array([[math.cos(roll), -math.sin(roll)], [math.sin(roll), math.cos(roll)]]) @ ((q.min(0) + q.max(0)) / 2)
        ds = [d for d in det(rgb) if d.get("refined")]
        ds = [d for d in ds if math.hypot(d["upright"][0] + d["upright"][2] / 2 - gc[0], d["upright"][1] + d["upright"][3] / 2 - gc[1]) < 0.4 * gw]
        if not ds:
            continue
        u = ds[0]["upright"]
        r = ds[0]["roll"]
        off = np.array([u[0] + u[2] / 2 - gc[0], u[1] + u[3] / 2 - gc[1]])
        # offset in the detected face frame, in detected box sides (what the runtime corrects)
        fo = np.array([[math.cos(-r), -math.sin(-r)], [math.sin(-r), math.cos(-r)]]) @ (-off)
        rows.append([fo[0] / (u[2] * 1.0), fo[1] / (u[3] * 1.0), gw / u[2], gh / u[3], math.degrees(r - roll)])
    a = np.array(rows)
    med = np.median(a, 0)
    print(f"{len(a)} faces; median: dx {med[0]:.4f} dy {med[1]:.4f} w-ratio {med[2]:.4f} h-ratio {med[3]:.4f} roll err {med[4]:.2f} deg;"
          f" std {a.std(0).round(4).tolist()}")
    print(f"CAL = ({med[0]:.4f}, {med[1]:.4f}, {med[2]:.4f}, {med[3]:.4f})")


if __name__ == "__main__":
    main()
