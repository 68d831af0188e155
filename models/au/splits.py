"""Train/validation split of the AU data set (.cache/au/meta.npz), by identity group.

Every sample has an identity group (build_dataset.py): a clip, or the clips that show the same
person; one photo; one named person of the expression set; or a whole 300-W set. A group is
entirely in train or entirely in validation, so no clip, person or photo set is in both.

Validation (deterministic):
  * the clips of VAL_CLIPS and every clip of the same identity group: winks of both eyes and
    brow raises (liveportrait_driving d1, d7), surprise / jaw open (d10), two MEAD emotion clips
    (surprised, strong happy), pyfeat's single face (with its face/no-face clips: same man), and
    two talking heads (videoretalking_face--2, spectre_lrs3 PbgB2TaYhio_00007);
  * 300-W validation photos (landmarks/val = LFPW-test); 300-W train photos are all train;
  * UTKFace and expression groups whose sha1(group) % 10 == 0 (about 10%).

Writes .cache/au/splits.json ({"train": [row indices], "val": [...], ...}) and
.cache/au/au_stats.json (per-AU mean, std, fraction > 0.5 of the teacher labels on each split),
and prints the statistics as a markdown table.

    python3 models/au/splits.py

Loading for training:

    from splits import load
    d = load()   # d["crops"] (N,128,128,3) uint8 memmap, d["meta"] dict of arrays, d["train"], d["val"]
"""
import argparse
import hashlib
import json
import sys
from collections import Counter, OrderedDict
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from aus import AU_NAMES  # noqa: E402
from build_dataset import OUT, SOURCES, clip_group  # noqa: E402

VAL_CLIPS = (
    "liveportrait_driving--d1",
    "liveportrait_driving--d7",
    "liveportrait_driving--d10",
    "spectre_mead--M024_level_2_surprised_010",
    "spectre_mead--W040_level_3_happy_029",
    "pyfeat_testdata--single_face",
    "videoretalking_face--2",
    "spectre_lrs3--PbgB2TaYhio_00007",
)
PHOTO_VAL_MOD = 10  # utk/expr: validation when sha1(group) % PHOTO_VAL_MOD == 0


def _hash_val(group):
    return int(hashlib.sha1(group.encode()).hexdigest(), 16) % PHOTO_VAL_MOD == 0


def assign(meta):
    """Boolean validation mask over the rows of meta."""
    source, group = meta["source"], meta["group"]
    val_groups = {clip_group(c) for c in VAL_CLIPS}
    is_val = np.zeros(len(source), bool)
    for i, (s, g) in enumerate(zip(source, group)):
        if s == "video":
            is_val[i] = g in val_groups
        elif s == "lm_val":
            is_val[i] = True
        elif s == "lm_train":
            is_val[i] = False
        else:
            is_val[i] = _hash_val(g)
    return is_val


def au_stats(labels):
    return OrderedDict((n, {"mean": float(labels[:, j].mean()), "std": float(labels[:, j].std()),
                            "frac_gt_0.5": float((labels[:, j] > 0.5).mean())})
                       for j, n in enumerate(AU_NAMES))


def markdown_table(stats):
    lines = ["| AU | train mean | train std | train >0.5 | val mean | val std | val >0.5 |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for n in AU_NAMES:
        a, b = stats["train"][n], stats["val"][n]
        lines.append(f"| {n} | {a['mean']:.3f} | {a['std']:.3f} | {100 * a['frac_gt_0.5']:.1f}% | "
                     f"{b['mean']:.3f} | {b['std']:.3f} | {100 * b['frac_gt_0.5']:.1f}% |")
    return "\n".join(lines)


def load(cache=OUT):
    """Crops (memmap), meta arrays and the split indices, as the training script needs them."""
    cache = Path(cache)
    meta = dict(np.load(cache / "meta.npz"))
    sp = json.loads((cache / "splits.json").read_text())
    if sp["n"] != len(meta["labels"]):
        raise SystemExit("splits.json does not match meta.npz: rerun models/au/splits.py")
    return {"crops": np.load(cache / "crops.npy", mmap_mode="r"), "meta": meta,
            "train": np.array(sp["train"], np.int64), "val": np.array(sp["val"], np.int64)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", default=str(OUT))
    args = ap.parse_args()
    cache = Path(args.cache)
    meta = dict(np.load(cache / "meta.npz"))
    is_val = assign(meta)
    src, grp, clip, labels = meta["source"], meta["group"], meta["clip"], meta["labels"]

    train_groups, val_groups = set(grp[~is_val]), set(grp[is_val])
    assert not train_groups & val_groups, "a group is on both sides"
    train_clips, val_clips = set(clip[~is_val & (src == "video")]), set(clip[is_val & (src == "video")])
    assert not train_clips & val_clips
    missing = [c for c in VAL_CLIPS if c not in val_clips]
    if missing:
        print(f"warning: validation clips without samples (a --limit run?): {missing}")

    summary = OrderedDict()
    for s in SOURCES:
        m = src == s
        summary[s] = {"train": int((m & ~is_val).sum()), "val": int((m & is_val).sum()),
                      "train_groups": len(set(grp[m & ~is_val])), "val_groups": len(set(grp[m & is_val]))}
    summary["total"] = {"train": int((~is_val).sum()), "val": int(is_val.sum()),
                        "train_groups": len(train_groups), "val_groups": len(val_groups)}
    clip_counts = Counter(clip[src == "video"])
    out = {
        "n": int(len(src)),
        "rule": "by identity group; val = VAL_CLIPS' groups + landmarks/val + sha1(group)%10==0 of utk/expr",
        "val_clips": sorted(val_clips),
        "train_clips": sorted(train_clips),
        "val_clip_frames": {c: clip_counts[c] for c in sorted(val_clips)},
        "val_video_groups": sorted(set(grp[is_val & (src == "video")])),
        "summary": summary,
        "train": np.flatnonzero(~is_val).tolist(),
        "val": np.flatnonzero(is_val).tolist(),
    }
    (cache / "splits.json").write_text(json.dumps(out))
    stats = {"train": au_stats(labels[~is_val]), "val": au_stats(labels[is_val]),
             "all": au_stats(labels)}
    (cache / "au_stats.json").write_text(json.dumps(stats, indent=1))

    print(f"{'source':9s} {'train':>7s} {'val':>6s} {'groups tr/val':>14s}")
    for s, v in summary.items():
        print(f"{s:9s} {v['train']:7d} {v['val']:6d} {v['train_groups']:7d}/{v['val_groups']:<6d}")
    print(f"\nvalidation clips ({len(val_clips)}): " + ", ".join(f"{c} ({clip_counts[c]})" for c in sorted(val_clips)))
    print(f"train clips: {len(train_clips)}\n")
    print(markdown_table(stats))
    print(f"\nwrote {cache / 'splits.json'} and {cache / 'au_stats.json'}")


if __name__ == "__main__":
    main()
