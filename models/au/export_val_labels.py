#!/usr/bin/env python3
"""Writes the teacher's AU labels of the validation clips (frame index -> 24 AUs) to
.cache/au/val_clip_labels.json, for models/au/eval_stability.js (which runs the JS pipeline).

    python3 models/au/export_val_labels.py
"""
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from dataset import load_dataset  # noqa: E402

ROOT = HERE.parents[1]


def main():
    d = load_dataset()
    va = d["val_idx"]
    out = {}
    for i in va:
        clip = str(d["clip"][i])
        if clip:
            out.setdefault(clip, {})[int(d["frame"][i])] = [round(float(v), 4) for v in d["labels"][i]]
    path = ROOT / ".cache" / "au" / "val_clip_labels.json"
    path.write_text(json.dumps(out))
    print(f"{len(out)} clips -> {path}")


if __name__ == "__main__":
    main()
