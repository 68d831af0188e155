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

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "models" / "au"))
from teacher import TEACHER_PATH, landmarker_options  # noqa: E402  (the teacher's own settings)


def main():
    video = sys.argv[1]
    model = sys.argv[2] if len(sys.argv) > 2 else TEACHER_PATH
    cap = cv2.VideoCapture(video)
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    frames = faces = 0
    with vision.FaceLandmarker.create_from_options(landmarker_options(True, model)) as landmarker:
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
