#!/usr/bin/env python3
"""Teacher labels for the face detector: MediaPipe Face Landmarker (../shared/data/teacher) run on the
development photos and video frames; writes every face's 478 mesh points per image to a cache.

    python3 models/detector/teacher_labels.py            # all sets -> /tmp/aumotion_detector/labels/*.pkl

Images where MediaPipe finds no face are retried once padded (30 % mean-colour border on every side),
so tight crops that its detector misses still get a teacher label (flag `padded`). Evaluation uses the
unpadded result as "MediaPipe's" answer and the padded one only as ground truth where no hand labels exist.
"""
import argparse
import pickle
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DATA, CACHE, TEACHER, VIDEO_EVAL_CLIPS, list_set  # noqa: E402


class MP:
    def __init__(self, num_faces=4):
        import mediapipe as mp
        from mediapipe.tasks.python import vision
        from mediapipe.tasks.python.core.base_options import BaseOptions
        self.mp = mp
        opts = vision.FaceLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(TEACHER)),
            running_mode=vision.RunningMode.IMAGE, num_faces=num_faces)
        self.lm = vision.FaceLandmarker.create_from_options(opts)

    def __call__(self, rgb):
        img = self.mp.Image(image_format=self.mp.ImageFormat.SRGB, data=np.ascontiguousarray(rgb))
        r = self.lm.detect(img)
        h, w = rgb.shape[:2]
        return [np.array([(p.x * w, p.y * h) for p in f], np.float32) for f in r.face_landmarks]


def label(mp, rgb, pad_frac=0.3):
    faces = mp(rgb)
    if faces:
        return faces, faces, False
    h, w = rgb.shape[:2]
    p = int(round(pad_frac * max(h, w)))
    mean = [int(v) for v in rgb.reshape(-1, 3).mean(0)]
    big = cv2.copyMakeBorder(rgb, p, p, p, p, cv2.BORDER_CONSTANT, value=mean)
    faces2 = [f - p for f in mp(big)]
    return [], faces2, True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default="lm_train,lm_val,utk,expr,video")
    ap.add_argument("--video-step", type=int, default=4)
    args = ap.parse_args()
    CACHE.mkdir(parents=True, exist_ok=True)
    mp = MP()
    for name in args.sets.split(","):
        t0 = time.time()
        out = []
        for item in list_set(name, video_step=args.video_step):
            rgb = item.pop("rgb")
            mp_faces, teacher, padded = label(mp, rgb)
            item.update(mp=mp_faces, teacher=teacher, padded=padded, shape=rgb.shape[:2])
            out.append(item)
        (CACHE / "labels").mkdir(exist_ok=True)
        with open(CACHE / "labels" / f"{name}.pkl", "wb") as f:
            pickle.dump(out, f)
        n_mp = sum(1 for o in out if o["mp"])
        n_t = sum(1 for o in out if o["teacher"])
        print(f"{name}: {len(out)} images, MediaPipe finds {n_mp}, teacher (with padding) {n_t}, {time.time()-t0:.0f}s", flush=True)


if __name__ == "__main__":
    main()
