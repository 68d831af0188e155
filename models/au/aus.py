"""The 24 facial action units (AUs) the regressor predicts, and their mapping from the
MediaPipe Face Landmarker teacher's 52 ARKit-style blendshapes.

Left/Right in AU_NAMES is the SUBJECT's own side (ARKit convention): eyeBlinkLeft is the
subject's left eye, which is on the image's RIGHT in a non-mirrored photo.

MediaPipe's own Left/Right was checked against our tracker's eye aspect ratios on wink clips
(check_left_right.py; numbers in DATASET.md): see TEACHER_LR_IS_IMAGE_SIDE below.
"""
import re
from pathlib import Path

import numpy as np


def _from_au_names_js():
    """AU_NAMES and ARKIT_SPLIT_AUS from web/src/auNames.js, their one home (the runtime's list):
    training and the browser can never disagree on the order or on which AUs ARKit splits."""
    src = (Path(__file__).resolve().parents[2] / "web" / "src" / "auNames.js").read_text()
    names = re.search(r"export const AU_NAMES = Object\.freeze\(\[(.*?)\]\)", src, re.S)
    split = re.search(r"export const ARKIT_SPLIT_AUS = new Set\(\[(.*?)\]\)", src, re.S)
    if not names or not split:
        raise RuntimeError("web/src/auNames.js no longer declares AU_NAMES / ARKIT_SPLIT_AUS as models/au/aus.py reads them")
    ids = lambda body: tuple(re.findall(r"'([A-Za-z]+)'", body))  # noqa: E731
    return ids(names.group(1)), ids(split.group(1))


AU_NAMES, ARKIT_SPLIT_AUS = _from_au_names_js()
NUM_AUS = len(AU_NAMES)
AU_INDEX = {n: i for i, n in enumerate(AU_NAMES)}

# The teacher's output order (face_landmarker.task v2; "_neutral" first, no tongueOut).
BLENDSHAPE_NAMES = (
    "_neutral", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "eyeBlinkLeft", "eyeBlinkRight",
    "eyeLookDownLeft", "eyeLookDownRight", "eyeLookInLeft", "eyeLookInRight", "eyeLookOutLeft",
    "eyeLookOutRight", "eyeLookUpLeft", "eyeLookUpRight", "eyeSquintLeft", "eyeSquintRight",
    "eyeWideLeft", "eyeWideRight", "jawForward", "jawLeft", "jawOpen", "jawRight", "mouthClose",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthFrownLeft", "mouthFrownRight", "mouthFunnel",
    "mouthLeft", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthPressLeft", "mouthPressRight",
    "mouthPucker", "mouthRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower",
    "mouthShrugUpper", "mouthSmileLeft", "mouthSmileRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthUpperUpLeft", "mouthUpperUpRight", "noseSneerLeft", "noseSneerRight",
)
BS_INDEX = {n: i for i, n in enumerate(BLENDSHAPE_NAMES)}

# Result of check_left_right.py on the liveportrait_driving wink clips: MediaPipe's "Left" is
# the subject's own left, as in ARKit (False = no swap needed). See DATASET.md for the numbers.
TEACHER_LR_IS_IMAGE_SIDE = False

# AUs averaged over the teacher's Left and Right (the ones ARKit splits).
_MEAN_LR = ARKIT_SPLIT_AUS


def _swap_lr_name(name):
    if "Left" in name:
        return name.replace("Left", "Right")
    if "Right" in name:
        return name.replace("Right", "Left")
    return name


def _mapping_matrix(swap):
    """52 -> 24 linear map W (aus = bs @ W)."""
    W = np.zeros((len(BLENDSHAPE_NAMES), NUM_AUS), np.float32)
    for j, au in enumerate(AU_NAMES):
        if au in _MEAN_LR:
            W[BS_INDEX[au + "Left"], j] = 0.5
            W[BS_INDEX[au + "Right"], j] = 0.5
        else:
            W[BS_INDEX[_swap_lr_name(au) if swap else au], j] = 1.0
    return W


MAPPING = _mapping_matrix(TEACHER_LR_IS_IMAGE_SIDE)


def blendshapes_to_aus(bs, names=BLENDSHAPE_NAMES, swap_lr=TEACHER_LR_IS_IMAGE_SIDE):
    """Teacher blendshape scores (..., 52) -> AUs (..., 24) float32 clipped to 0..1.

    `names` is the teacher's category order (checked against BLENDSHAPE_NAMES); `swap_lr`
    exchanges the teacher's Left/Right (only if its Left were the image's left)."""
    if tuple(names) != BLENDSHAPE_NAMES:
        raise ValueError(f"unexpected teacher blendshape order: {names}")
    W = MAPPING if swap_lr == TEACHER_LR_IS_IMAGE_SIDE else _mapping_matrix(swap_lr)
    return np.clip(np.asarray(bs, np.float32) @ W, 0.0, 1.0).astype(np.float32)


# Horizontal flip of a crop: flipped_aus = aus[..., LEFT_RIGHT] (eyeBlinkLeft <-> eyeBlinkRight,
# jawLeft <-> jawRight, ...). An involution: LEFT_RIGHT[LEFT_RIGHT] == identity.
LEFT_RIGHT = np.array([AU_INDEX[_swap_lr_name(n)] for n in AU_NAMES], np.int64)

assert all(LEFT_RIGHT[LEFT_RIGHT] == np.arange(NUM_AUS))
assert len(set(AU_NAMES)) == NUM_AUS == 24
