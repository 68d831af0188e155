"""The AU training set (.cache/au/, made by build_dataset.py and split by splits.py) in memory."""
from pathlib import Path

import numpy as np

from splits import load


def load_dataset():
    d = load()
    meta = d["meta"]
    return {
        "crops": np.ascontiguousarray(d["crops"]),  # ~50 KB a sample; random access needs RAM
        "labels": meta["labels"].astype(np.float32),
        "train_idx": np.asarray(d["train"], np.int64),
        "val_idx": np.asarray(d["val"], np.int64),
        "kind": meta["source"],
        "clip": meta["clip"],
        "frame": meta["frame"],
    }


def load_synth(which):
    """The synthetic set (models/au/synth/build_synth_dataset.py): crops and exact labels, or None."""
    d = Path(__file__).resolve().parents[2] / ".cache" / "au" / "synth" / which
    if not (d / "meta.npz").exists():
        return None
    meta = np.load(d / "meta.npz")
    return {"crops": np.load(d / "crops.npy"), **{k: meta[k] for k in meta.files}}
