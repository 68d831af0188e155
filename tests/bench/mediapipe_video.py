#!/usr/bin/env python3
"""MediaPipe's native Face Landmarker over one video, the way a Python user batch-processes a clip:
decode with OpenCV, VIDEO mode, blendshapes and the transformation matrix on, one face. The whole
process is what tests/bench/cli_vs_mediapipe.mjs times (start, imports, model load, decode, frames).

    python3 tests/bench/mediapipe_video.py <video> [model.task]    # prints {"frames": N, "faces": M}
"""
import json
import sys
from pathlib import Path

import cv2
import mediapipe as mp
from mediapipe.tasks.python import vision
from mediapipe.tasks.python.core.base_options import BaseOptions

ROOT = Path(__file__).resolve().parents[2]


def main():
    video = sys.argv[1]
    model = sys.argv[2] if len(sys.argv) > 2 else str(ROOT.parent / "shared" / "data" / "teacher" / "face_landmarker.task")
    opts = vision.FaceLandmarkerOptions(base_options=BaseOptions(model_asset_path=model), running_mode=vision.RunningMode.VIDEO,
                                        num_faces=1, output_face_blendshapes=True, output_facial_transformation_matrixes=True)
    cap = cv2.VideoCapture(video)
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    frames = faces = 0
    with vision.FaceLandmarker.create_from_options(opts) as landmarker:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            r = landmarker.detect_for_video(mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb), int(round(frames * 1000 / fps)))
            faces += bool(r.face_blendshapes)
            frames += 1
    print(json.dumps({"frames": frames, "faces": faces}))


if __name__ == "__main__":
    main()
