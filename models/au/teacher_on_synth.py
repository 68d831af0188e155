#!/usr/bin/env python3
"""The teacher (MediaPipe Face Landmarker) on the synthetic one-AU ramps: what it reads on the renders
whose exact weights we know, per AU, by the ramp bar's definitions (evaluate.ramp_scores), and what it
reads on the neutral renders (every AU at 0). Where it reads an AU on the neutral face, the two label
sources disagree on what "0" looks like; where it does not follow a ramp, the synthetic labels are the
only source of that AU.

    python3 models/au/teacher_on_synth.py                 # .cache/au/synth/val -> .cache/au/synth/val/teacher.json
    python3 models/au/teacher_on_synth.py --set DIR --out J
    python3 models/au/teacher_on_synth.py --rest-dirs OUT/none OUT/browDown1   # renders of render_rest_probe.mjs

Needs the renders of `bash models/au/synth/build.sh` (images/ and samples.jsonl) and ../shared's teacher
model. About 2.5 min for the 2,160 validation renders on one core.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from aus import AU_INDEX, AU_NAMES, blendshapes_to_aus  # noqa: E402
from evaluate import OFF_WEIGHT, ramp_scores, rounded  # noqa: E402

ROOT = HERE.parents[1]


def teacher_aus(paths):
    """The teacher's 24 AUs on every image (NaN where it finds no face)."""
    from teacher import Teacher
    teacher = Teacher(video=False)
    out = np.full((len(paths), len(AU_NAMES)), np.nan, np.float32)
    try:
        for row, path in enumerate(paths):
            found = teacher(np.asarray(Image.open(path).convert("RGB")))
            if found is not None:
                out[row] = blendshapes_to_aus(found.blendshapes)
    finally:
        teacher.close()
    return out


def rest_probe(dirs):
    """The teacher's mean AUs on each directory of neutral renders (render_rest_probe.mjs)."""
    shown = ("browOuterUpLeft", "browOuterUpRight", "browDownLeft", "browDownRight", "eyeWideLeft", "mouthPucker")
    print("| rest offsets | renders (teacher found) | " + " | ".join(shown) + " |")
    print("|---" * (len(shown) + 2) + "|")
    for d in map(Path, dirs):
        aus = teacher_aus(sorted(d.glob("*.jpg")))
        found = aus[~np.isnan(aus[:, 0])]
        means = " | ".join(f"{found[:, AU_INDEX[a]].mean():.3f}" for a in shown)
        print(f"| {d.name} | {len(aus)} ({len(found)}) | {means} |")


def per_au(specs, aus):
    au = np.array([s["ramp_au"] for s in specs])
    weight = np.array([s["ramp_weight"] for s in specs], np.float64)
    ident = np.array([s["identity"] for s in specs])
    found = ~np.isnan(aus[:, 0])
    neutral = found & (weight <= OFF_WEIGHT)
    table = {}
    for k, name in enumerate(AU_NAMES):
        rows = found & (au == k)
        s = ramp_scores(weight[rows], aus[rows], k, ident[rows])
        table[name] = {"renders": int((au == k).sum()), "found": int(rows.sum()), "r": rounded(s["r"]),
                       "out_at_1": rounded(s["out_at_1"]), "out_at_0": rounded(s["out_at_0"]),
                       "neutral_mean": rounded(float(aus[neutral, k].mean())),
                       "neutral_by_identity": {str(i): rounded(float(aus[neutral & (ident == i), k].mean())) for i in np.unique(ident[neutral])}}
    return table, int(neutral.sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", default=str(ROOT / ".cache" / "au" / "synth" / "val"))
    ap.add_argument("--out", default=None, help="JSON (default: teacher.json in --set)")
    ap.add_argument("--rest-dirs", nargs="+", help="only: the teacher's means on these directories of neutral renders")
    args = ap.parse_args()
    if args.rest_dirs:
        return rest_probe(args.rest_dirs)
    set_dir = Path(args.set)
    specs = [json.loads(line) for line in (set_dir / "samples.jsonl").read_text().splitlines() if line.strip()]
    table, neutral = per_au(specs, teacher_aus([set_dir / "images" / f"{s['i']:06d}.jpg" for s in specs]))
    out = Path(args.out) if args.out else set_dir / "teacher.json"
    out.write_text(json.dumps({"set": str(set_dir), "renders": len(specs), "neutral_renders_found": neutral, "per_au": table}, indent=1) + "\n")
    print(f"| AU | teacher on the neutral renders (by identity) | out@1 | r |\n|---|---|---|---|")
    for name, s in table.items():
        by_id = " / ".join(f"{v:.2f}" for v in s["neutral_by_identity"].values())
        r = "flat" if s["r"] is None else f"{s['r']:.2f}"
        print(f"| {name} | {s['neutral_mean']:.3f} ({by_id}) | {s['out_at_1']:.3f} | {r} |")
    print(f"-> {out}")


if __name__ == "__main__":
    main()
