"""ctypes wrapper of the full face tracker (detector -> SDM -> EPnP) through the C ABI of
wasm/src/capi.cpp, loaded from the native build build/native/libaumotion.so
(`bash wasm/build-native.sh`). This is exactly what the browser runs, frame by frame.

    t = Tracker()                 # loads models/sdm68.bin and models/face_detector.bin
    t.reset()                     # before each new photo or clip
    r = t.process(rgba)           # HxWx4 uint8; None (no face) or a TrackResult

The result layout and the option keys are not copied here: the core reports them (au_abi_json,
defined once in wasm/src/abi.hpp), read once at import by abi().
"""
import ctypes
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
sys.path.insert(0, str(ROOT / "models" / "tools"))
import native  # noqa: E402  (loads build/native/libaumotion.so, or says how to build it)

ABI_VERSION = 1  # the version of the core's ABI this code reads (wasm/src/abi.hpp kVersion)

_declared = False
_abi = None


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
        if hasattr(L, "au_abi_json"):
            L.au_abi_json.restype = ctypes.c_char_p
        _declared = True
    return L


def abi():
    """The core's ABI as it reports it (au_abi_json): {"version", "maxFrameSide", "minBoxSide", "resultSize",
    "result": {field: {"offset", "length"}}, "poseSize", "pose", "options": {name: key},
    "modes": [...], "status": {name: code}}. Read once."""
    global _abi
    if _abi is None:
        L = lib()
        if not hasattr(L, "au_abi_json"):
            raise SystemExit(f"{native.LIB_PATH} is older than this code (no au_abi_json): run `bash wasm/build-native.sh`")
        a = json.loads(L.au_abi_json().decode())
        if a["version"] != ABI_VERSION:
            raise SystemExit(f"{native.LIB_PATH} has ABI version {a['version']}, this code reads {ABI_VERSION}: rebuild it")
        _abi = a
    return _abi


def _field(name):
    """The slice of the result array that holds `name`."""
    f = abi()["result"][name]
    return slice(f["offset"], f["offset"] + f["length"])


# Option keys of au_tracker_set_option, by the core's names (set_option also takes the names).
_OPTIONS = abi()["options"]
OPT_ACQUIRE = _OPTIONS["acquireThreshold"]
OPT_KEEP = _OPTIONS["keepThreshold"]
OPT_MIN_EYE_DIST = _OPTIONS["minEyeDistance"]
OPT_DET_MAX_SIDE = _OPTIONS["detectorMaxInputSide"]
OPT_DET_MIN_NEIGHBORS = _OPTIONS["detectorMinNeighbors"]
OPT_DET_SCALE = _OPTIONS["detectorScaleFactor"]

# Slices of the result array (au_tracker_result), from the core's layout.
RES_CONF = _field("confidence")
RES_LM = _field("landmarks")
RES_YPR = _field("yawPitchRoll")
RES_POSE_OK = _field("poseOk")


# The tracker the shipped AU data set (and so models/au24.onnx) was built with, by git revision: its
# SDM model file and its C++ core. Its landmark stages are today's; its confidence head, which decides
# which photos, frames and renders count as found, is the one before issue 13 taught it dim frames
# (models/MODEL_CARD_sdm68.md); its core sums the SDM regression in float, where today's sums it in
# integers (landmarks within 0.03 px, so crops differ by 1 grey level in 0.25 % of their bytes). The AU
# builders default to it, so their defaults rebuild the shipped set byte for byte; `--sdm models/sdm68.bin`
# builds with today's tracker (model and core; a few dozen rows differ: a retrain on it measured teacher
# loss 0.149 against 0.139, i.e. training variance, so that model was not shipped). Move the pin with a
# retrain.
DATASET_SDM_REVISION = "93d247e"


def _from_history(*git_args, what):
    """stdout of `git <git_args>` (something of DATASET_SDM_REVISION), or a clear exit naming `what`."""
    got = subprocess.run(["git", "-C", str(ROOT), *git_args], capture_output=True)
    if got.returncode != 0 or not got.stdout:
        raise SystemExit(f"the AU data set is built with the tracker of commit {DATASET_SDM_REVISION}, whose {what} "
                         f"this checkout's git history lacks ({got.stderr.decode().strip()}); "
                         "clone with history, or pass --sdm models/sdm68.bin to build with today's tracker")
    return got.stdout


def dataset_sdm():
    """Path of the pinned SDM model (DATASET_SDM_REVISION), taken from git history into .cache/au/ once."""
    out = ROOT / ".cache" / "au" / f"sdm68-{DATASET_SDM_REVISION}.bin"
    if not out.exists():
        data = _from_history("show", f"{DATASET_SDM_REVISION}:models/sdm68.bin", what="models/sdm68.bin")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(data)
    return out


def dataset_core():
    """Path of the pinned revision's native core (libaumotion.so), built once into .cache/au/ by that
    revision's own wasm/build-native.sh from its own sources (needs g++)."""
    out = ROOT / ".cache" / "au" / f"core-{DATASET_SDM_REVISION}" / "libaumotion.so"
    if out.exists():
        return out
    import io
    import shutil
    import tarfile
    import tempfile
    archive = _from_history("archive", DATASET_SDM_REVISION, "wasm", what="wasm/ (the C++ core)")
    with tempfile.TemporaryDirectory() as tmp:
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tmp)
        built = subprocess.run(["bash", "wasm/build-native.sh"], cwd=tmp, capture_output=True, text=True)
        if built.returncode != 0:
            raise SystemExit(f"building the core of commit {DATASET_SDM_REVISION} failed:\n{built.stderr[-2000:]}")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(Path(tmp) / "build" / "native" / "libaumotion.so", out)
    return out


def dataset_tracker(sdm=None):
    """(SDM model path, native core path) for the AU data builders: the pinned revision's pair, or,
    given `sdm` (--sdm), that model with today's core (build/native)."""
    if sdm:
        return str(sdm), str(native.LIB_PATH)
    return str(dataset_sdm()), str(dataset_core())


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
        self._n = abi()["resultSize"]
        if L.au_result_size() != self._n:
            raise RuntimeError(f"au_result_size() {L.au_result_size()} != the ABI's resultSize {self._n}")
        for fn, path in ((L.au_tracker_load_sdm, sdm), (L.au_tracker_load_detector, detector)):
            buf = np.frombuffer(Path(path).read_bytes(), np.uint8).copy()
            rc = fn(self._h, buf.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)), len(buf))
            if rc != 0:
                raise ValueError(f"{path}: {L.au_tracker_error(self._h).decode()}")

    def set_option(self, key, value):
        """`key`: an OPT_* key or the core's option name (e.g. "detectorMaxInputSide")."""
        if isinstance(key, str):
            if key not in _OPTIONS:
                raise ValueError(f"unknown tracker option {key!r} (known: {', '.join(_OPTIONS)})")
            key = _OPTIONS[key]
        if self._L.au_tracker_set_option(self._h, int(key), float(value)) != 0:
            raise ValueError(f"bad tracker option {key}={value}: {self._L.au_tracker_error(self._h).decode()}")

    def reset(self):
        self._L.au_tracker_reset(self._h)

    def _upload(self, rgba):
        h, w = rgba.shape[:2]
        assert rgba.ndim == 3 and rgba.shape[2] == 4 and rgba.dtype == np.uint8
        ptr = self._L.au_tracker_frame_buffer(self._h, w, h, 4)
        if not ptr:
            raise ValueError(f"frame of {w}x{h} rejected: {self._L.au_tracker_error(self._h).decode()}")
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
            confidence=float(res[RES_CONF][0]),
            landmarks=res[RES_LM].reshape(68, 2).astype(np.float32),
            yaw_pitch_roll=res[RES_YPR].astype(np.float32),
            pose_ok=bool(res[RES_POSE_OK][0] > 0),
        )

    def __del__(self):
        if getattr(self, "_h", None):
            self._L.au_tracker_destroy(self._h)
            self._h = None
