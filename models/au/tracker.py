"""ctypes wrapper of the full face tracker (detector -> SDM -> EPnP) through the C ABI of
wasm/src/capi.cpp, loaded from the native build build/native/libaumotion.so
(`bash wasm/build-native.sh`). This is exactly what the browser runs, frame by frame.

    t = Tracker()                 # loads models/sdm68.bin and models/face_detector.bin
    t.reset()                     # before each new photo or clip
    r = t.process(rgba)           # HxWx4 uint8; None (no face) or a TrackResult
"""
import ctypes
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
sys.path.insert(0, str(ROOT / "models" / "tools"))
import native  # noqa: E402  (loads build/native/libaumotion.so, or says how to build it)

# Option keys of au_tracker_set_option (capi.cpp).
OPT_ACQUIRE, OPT_KEEP, OPT_MIN_EYE_DIST, OPT_DET_MAX_SIDE, OPT_DET_MIN_NEIGHBORS, OPT_DET_SCALE = range(6)

# Result layout (capi.cpp kRes*).
RES_FACE, RES_MODE, RES_CONF, RES_BOX, RES_LM = 0, 1, 2, 3, 7
RES_QUAT = RES_LM + 136
RES_YPR = RES_QUAT + 4
RES_TRANS = RES_YPR + 3
RES_REPROJ = RES_TRANS + 3
RES_POSE_OK = RES_REPROJ + 1

_declared = False


def lib():
    """The native library of models/tools/native.py, with the tracker ABI's signatures declared."""
    global _declared
    L = native.lib
    if not _declared:
        vp, i, f = ctypes.c_void_p, ctypes.c_int, ctypes.c_float
        u8p = ctypes.POINTER(ctypes.c_uint8)
        L.au_result_size.restype = i
        L.au_tracker_create.restype = vp
        L.au_tracker_destroy.argtypes = [vp]
        L.au_tracker_error.argtypes = [vp]
        L.au_tracker_error.restype = ctypes.c_char_p
        L.au_tracker_load_sdm.argtypes = [vp, u8p, i]
        L.au_tracker_load_sdm.restype = i
        L.au_tracker_load_detector.argtypes = [vp, u8p, i]
        L.au_tracker_load_detector.restype = i
        L.au_tracker_frame_buffer.argtypes = [vp, i, i, i]
        L.au_tracker_frame_buffer.restype = u8p
        L.au_tracker_process.argtypes = [vp, i, i, i]
        L.au_tracker_process.restype = i
        L.au_tracker_result.argtypes = [vp]
        L.au_tracker_result.restype = ctypes.POINTER(ctypes.c_float)
        L.au_tracker_fit_box.argtypes = [vp, i, i, i, f, f, f, f, i]
        L.au_tracker_fit_box.restype = i
        L.au_tracker_reset.argtypes = [vp]
        L.au_tracker_set_option.argtypes = [vp, i, f]
        L.au_tracker_set_option.restype = i
        _declared = True
    return L


@dataclass
class TrackResult:
    confidence: float
    landmarks: np.ndarray      # 68 x 2 float32, pixels of the processed frame, iBUG order
    yaw_pitch_roll: np.ndarray  # 3 float32 degrees (three.js convention, see wasm/src/epnp.hpp)
    pose_ok: bool


class Tracker:
    def __init__(self, sdm=MODELS / "sdm68.bin", detector=MODELS / "face_detector.bin"):
        L = lib()
        self._L = L
        self._h = L.au_tracker_create()
        if not self._h:
            raise MemoryError("au_tracker_create failed")
        self._n = L.au_result_size()
        for fn, path in ((L.au_tracker_load_sdm, sdm), (L.au_tracker_load_detector, detector)):
            buf = np.frombuffer(Path(path).read_bytes(), np.uint8).copy()
            rc = fn(self._h, buf.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)), len(buf))
            if rc != 0:
                raise ValueError(f"{path}: {L.au_tracker_error(self._h).decode()}")

    def set_option(self, key, value):
        if self._L.au_tracker_set_option(self._h, int(key), float(value)) != 0:
            raise ValueError(f"bad tracker option {key}={value}")

    def reset(self):
        self._L.au_tracker_reset(self._h)

    def _upload(self, rgba):
        h, w = rgba.shape[:2]
        assert rgba.ndim == 3 and rgba.shape[2] == 4 and rgba.dtype == np.uint8
        ptr = self._L.au_tracker_frame_buffer(self._h, w, h, 4)
        if not ptr:
            raise ValueError(f"frame of {w}x{h} rejected")
        ctypes.memmove(ptr, np.ascontiguousarray(rgba).ctypes.data, w * h * 4)
        return w, h

    def process(self, rgba):
        """Tracks one RGBA frame (HxWx4 uint8). Returns a TrackResult, or None if no face."""
        w, h = self._upload(rgba)
        return self._result(self._L.au_tracker_process(self._h, w, h, 4))

    def fit_box(self, rgba, box, prior="landmarks"):
        """One SDM fit from a face box [x, y, w, h] (no detector): how a tracked frame starts from
        the last frame's landmark box. Returns a TrackResult, or None if the fit was rejected."""
        w, h = self._upload(rgba)
        return self._result(self._L.au_tracker_fit_box(self._h, w, h, 4, *map(float, box), 1 if prior == "detector" else 0))

    def _result(self, rc):
        if rc < 0:
            raise RuntimeError(self._L.au_tracker_error(self._h).decode())
        if rc == 0:
            return None
        res = np.ctypeslib.as_array(self._L.au_tracker_result(self._h), (self._n,)).copy()
        return TrackResult(
            confidence=float(res[RES_CONF]),
            landmarks=res[RES_LM:RES_LM + 136].reshape(68, 2).astype(np.float32),
            yaw_pitch_roll=res[RES_YPR:RES_YPR + 3].astype(np.float32),
            pose_ok=bool(res[RES_POSE_OK] > 0),
        )

    def __del__(self):
        if getattr(self, "_h", None):
            self._L.au_tracker_destroy(self._h)
            self._h = None
