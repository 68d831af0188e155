"""The MediaPipe Face Landmarker teacher (../shared/data/teacher/face_landmarker.task, PyPI
`mediapipe` 1.2.2 Tasks API): 52 blendshape scores and the facial transformation matrix.

    t = Teacher(video=False)          # IMAGE running mode (photos)
    out = t(rgb)                      # HxWx3 uint8 RGB -> TeacherResult or None
    t = Teacher(video=True)           # VIDEO running mode: one instance per clip,
    out = t(rgb, timestamp_ms)        # timestamps strictly increasing

Pose convention (derived in check_left_right.py, see DATASET.md): the transformation matrix M
maps the canonical face model (cm; +x = the subject's left, +y = up, +z = out of the face) into
MediaPipe's camera frame (+x right, +y up, +z toward the viewer), i.e. the same frames as our
tracker's three.js convention (wasm/src/epnp.hpp). We decompose R = M[:3,:3] exactly like
wasm/src/epnp.cpp matrixToYawPitchRoll: R = Ry(yaw) * Rx(-pitch) * Rz(roll), degrees;
yaw > 0 = the subject turns to their own left, pitch > 0 = looks up, roll > 0 = counter-clockwise
as the viewer sees it. The empirical check against our tracker's EPnP pose is in DATASET.md.
"""
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TEACHER_PATH = ROOT.parent / "shared" / "data" / "teacher" / "face_landmarker.task"

os.environ.setdefault("GLOG_minloglevel", "2")  # silence MediaPipe's INFO/WARNING chatter


@dataclass
class TeacherResult:
    blendshapes: np.ndarray     # 52 float32, teacher order (BLENDSHAPE_NAMES in aus.py)
    matrix: np.ndarray          # 4x4 float32 facial transformation matrix
    yaw_pitch_roll: np.ndarray  # 3 float32 degrees (convention above)
    landmarks: np.ndarray       # 478 x 2 float32, pixels


def matrix_to_yaw_pitch_roll(R):
    """Same decomposition as wasm/src/epnp.cpp matrixToYawPitchRoll (R row-major 3x3)."""
    R = np.asarray(R, np.float64)
    s = float(np.clip(-R[1, 2], -1.0, 1.0))
    if abs(s) < 0.9999999:
        yaw = np.arctan2(R[0, 2], R[2, 2])
        roll = np.arctan2(R[1, 0], R[1, 1])
    else:
        yaw = np.arctan2(-R[2, 0], R[0, 0])
        roll = 0.0
    return np.degrees([yaw, -np.arcsin(s), roll]).astype(np.float32)


def _orthonormal(R):
    """Nearest rotation (the matrix may carry a scale from MediaPipe's Procrustes fit)."""
    u, _, vt = np.linalg.svd(np.asarray(R, np.float64))
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return r


def landmarker_options(video, model=TEACHER_PATH):
    """The Face Landmarker as the teacher (and the bench's native MediaPipe) runs it: one face,
    blendshapes and the transformation matrix on; VIDEO or IMAGE mode."""
    from mediapipe.tasks.python import vision
    from mediapipe.tasks.python.core.base_options import BaseOptions
    return vision.FaceLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=str(model)),
        running_mode=vision.RunningMode.VIDEO if video else vision.RunningMode.IMAGE,
        num_faces=1,
        output_face_blendshapes=True,
        output_facial_transformation_matrixes=True,
    )


class Teacher:
    def __init__(self, video=False, model=TEACHER_PATH):
        import mediapipe as mp
        from mediapipe.tasks.python import vision
        self._mp = mp
        self.video = video
        self._lm = vision.FaceLandmarker.create_from_options(landmarker_options(video, model))
        self.names = None

    def __call__(self, rgb, timestamp_ms=None):
        mp = self._mp
        img = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(rgb[..., :3]))
        r = self._lm.detect_for_video(img, int(timestamp_ms)) if self.video else self._lm.detect(img)
        if not r.face_blendshapes or not r.facial_transformation_matrixes:
            return None
        cats = r.face_blendshapes[0]
        if self.names is None:
            self.names = [c.category_name for c in cats]
        bs = np.array([c.score for c in cats], np.float32)
        M = np.asarray(r.facial_transformation_matrixes[0], np.float32).reshape(4, 4)
        h, w = rgb.shape[:2]
        lm = np.array([(p.x * w, p.y * h) for p in r.face_landmarks[0]], np.float32)
        return TeacherResult(bs, M, matrix_to_yaw_pitch_roll(_orthonormal(M[:3, :3])), lm)

    def close(self):
        if getattr(self, "_lm", None) is not None:
            self._lm.close()
            self._lm = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
