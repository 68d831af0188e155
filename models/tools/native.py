"""ctypes bindings to the native build of the C++ core (build/libaumotion_train.so).

Training and evaluation call the same feature and cascade code that the browser runs in WASM.
Build it with `bash wasm/build-native.sh`.
"""
import ctypes
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
# AUMOTION_NATIVE_LIB: another build of the core (the AU data builders load the pinned revision's,
# models/au/tracker.py dataset_core()).
LIB_PATH = Path(os.environ.get("AUMOTION_NATIVE_LIB") or ROOT / "build" / "native" / "libaumotion.so")

_f32p = ctypes.POINTER(ctypes.c_float)
_u8p = ctypes.POINTER(ctypes.c_uint8)


def _load():
    if not LIB_PATH.exists():
        raise SystemExit(f"{LIB_PATH} is missing: run `bash wasm/build-native.sh` first")
    lib = ctypes.CDLL(str(LIB_PATH))
    lib.au_train_features.argtypes = [_u8p, ctypes.c_int, ctypes.c_int, _f32p, _f32p, ctypes.c_float, _f32p]
    lib.au_train_features.restype = ctypes.c_int
    lib.au_train_model_load.argtypes = [_u8p, ctypes.c_int]
    lib.au_train_model_load.restype = ctypes.c_void_p
    lib.au_train_model_free.argtypes = [ctypes.c_void_p]
    lib.au_train_model_fit.argtypes = [ctypes.c_void_p, _u8p, ctypes.c_int, ctypes.c_int, _f32p]
    lib.au_train_model_fit.restype = ctypes.c_float
    lib.au_train_last_error.restype = ctypes.c_char_p
    if hasattr(lib, "au_train_detect"):
        lib.au_train_detect.argtypes = [ctypes.c_void_p, _u8p, ctypes.c_int, ctypes.c_int, _f32p, ctypes.c_int]
        lib.au_train_detect.restype = ctypes.c_int
        lib.au_train_detector_load.argtypes = [_u8p, ctypes.c_int]
        lib.au_train_detector_load.restype = ctypes.c_void_p
    return lib


lib = _load()


def _ptr(a, t):
    return a.ctypes.data_as(t)


def features(gray, shape, frame, patch_size, out=None):
    """HOG features (68*128) of `shape` (68x2, pixels) oriented by `frame` (a, b, tx, ty)."""
    h, w = gray.shape
    shape = np.ascontiguousarray(shape, np.float32)
    frame = np.ascontiguousarray(frame, np.float32)
    if out is None:
        out = np.empty(68 * 128, np.float32)
    rc = lib.au_train_features(_ptr(gray, _u8p), w, h, _ptr(shape, _f32p), _ptr(frame, _f32p), patch_size, _ptr(out, _f32p))
    if rc != 0:
        raise ValueError("au_train_features rejected its arguments")
    return out


def _load(loader, data: bytes):
    """A native model handle from a file's bytes (the loader checks them), or ValueError with the reason."""
    buf = np.frombuffer(data, np.uint8).copy()
    handle = loader(_ptr(buf, _u8p), len(buf))
    if not handle:
        raise ValueError(lib.au_train_last_error().decode())
    return handle


class Model:
    """A trained SDM model file loaded into the native runtime."""

    def __init__(self, data: bytes):
        self._h = _load(lib.au_train_model_load, data)

    def fit(self, gray, shape):
        h, w = gray.shape
        s = np.ascontiguousarray(shape, np.float32).copy()
        conf = lib.au_train_model_fit(self._h, _ptr(gray, _u8p), w, h, _ptr(s, _f32p))
        return s, float(conf)

    def __del__(self):
        if getattr(self, "_h", None):
            lib.au_train_model_free(self._h)


class Detector:
    def __init__(self, data: bytes):
        self._h = _load(lib.au_train_detector_load, data)
        self._out = np.zeros((64, 5), np.float32)

    def detect(self, gray):
        h, w = gray.shape
        n = lib.au_train_detect(self._h, _ptr(gray, _u8p), w, h, _ptr(self._out, _f32p), 64)
        return self._out[:max(n, 0)].copy()


def rgb_to_gray(rgb):
    """The runtime's RGBA->luma conversion (BT.601, 14-bit fixed point), bit-exact."""
    r, g, b = (rgb[..., i].astype(np.uint32) for i in range(3))
    return ((r * 4899 + g * 9617 + b * 1868 + 8192) >> 14).astype(np.uint8)


if hasattr(lib, "au_train_crop"):
    lib.au_train_crop.argtypes = [_u8p, ctypes.c_int, ctypes.c_int, _f32p, ctypes.c_int, _u8p]
    lib.au_train_crop.restype = ctypes.c_int


def crop_face(rgba, landmarks, size):
    """The runtime's aligned face crop (size x size x 3 RGB uint8) of an RGBA HxWx4 frame."""
    rgba = np.ascontiguousarray(rgba, np.uint8)
    h, w = rgba.shape[:2]
    lm = np.ascontiguousarray(landmarks, np.float32)
    out = np.empty((size, size, 3), np.uint8)
    if lib.au_train_crop(_ptr(rgba, _u8p), w, h, _ptr(lm, _f32p), size, _ptr(out, _u8p)) != 0:
        raise ValueError("au_train_crop rejected its arguments")
    return out
