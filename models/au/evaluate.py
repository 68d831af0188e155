#!/usr/bin/env python3
"""Measures an AU model (ONNX) per AU, beside MediaPipe where there is a MediaPipe value, and writes
one JSON that the model card (models/au/model_card.py) and docs/BENCHMARKS.md (tests/bench/bench.js)
read: their AU tables are generated from it, never typed.

    python3 models/au/evaluate.py                                # models/au24.int8.onnx -> models/au24.eval.json
    python3 models/au/evaluate.py --au-response /tmp/aur         # + ../shared/tools/au_response/run.sh --out /tmp/aur
    python3 models/au/evaluate.py --model models/au24.onnx --out /tmp/float.eval.json

Sections; each is {"skipped": "<why>"} when its input is missing:
  synthetic_ramps     held-out synthetic identities, one AU ramped at a time (.cache/au/synth/val):
                      r(set weight, output), output at weight 1 and 0, crosstalk; bar r >= 0.8, crosstalk <= 0.2
  expression_auroc    expression photos (.cache/au, source "expr"): AUROC vs neutral, ours vs MediaPipe
  teacher_validation  loss against the teacher on the validation split (train_au.metrics), all AUs and
                      the AUs the teacher moves: the no-regression check
  au_response         ../shared/tools/au_response results (rendered ARKit avatars), copied per AU
  clip_curves         liveportrait driving clips: ours vs MediaPipe on the AUs the teacher misses;
                      also draws docs/au_curves.png

"MediaPipe" on the dataset's rows is the teacher's label: MediaPipe Face Landmarker's blendshapes
mapped to our 24 AUs (aus.py) on the same photo or frame. Ours is the ONNX model on the crop, with
the evaluation preprocessing of train_au.to_input (RGB / 255, CHW, antialiased bilinear 128 -> 96).
"""
import argparse
import hashlib
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from aus import AU_INDEX, AU_NAMES  # noqa: E402

CACHE = ROOT / ".cache" / "au"
# The bar on held-out synthetic ramps (issue 12, "Done when").
R_BAR, CROSSTALK_BAR = 0.8, 0.2
ON_WEIGHT, OFF_WEIGHT = 0.99, 1e-6
FLAT_STD = 0.005  # as ../shared/tools/au_response/eval.py: an output this still has no meaningful r
TEACHER_MOVES_STD = 0.05  # as train_au.metrics: r is reported where the teacher's std is above this

# ---------------------------------------------------------------------------------------------
# Statistics


def pearson(a, b):
    """Pearson r, or None where either series is (near) constant: r would be noise."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if len(a) < 3 or a.std() < 1e-9 or b.std() < FLAT_STD:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def mean_or_none(x):
    return float(np.mean(x)) if len(x) else None


def average_ranks(x):
    """Ranks 1..n, ties sharing their mean rank (as the Mann-Whitney U statistic needs)."""
    order = np.argsort(x, kind="mergesort")
    sorted_x = x[order]
    ranks = np.empty(len(x))
    starts = np.flatnonzero(np.r_[True, sorted_x[1:] != sorted_x[:-1]])
    ends = np.r_[starts[1:], len(x)]
    for s, e in zip(starts, ends):
        ranks[order[s:e]] = (s + e + 1) / 2
    return ranks


def auroc(pos, neg):
    """P(a positive scores above a negative), ties counted half: the Mann-Whitney U / (n1 n2)."""
    if not len(pos) or not len(neg):
        return None
    ranks = average_ranks(np.concatenate([pos, neg]))
    u = ranks[:len(pos)].sum() - len(pos) * (len(pos) + 1) / 2
    return float(u / (len(pos) * len(neg)))


def paired_auroc_diff_ci(ours, theirs, is_pos, reps=1000, seed=0):
    """95% bootstrap interval of AUROC(ours) - AUROC(theirs) on the same photos (positives and
    negatives resampled apart, so each draw keeps both classes)."""
    pos, neg = np.flatnonzero(is_pos), np.flatnonzero(~is_pos)
    if len(pos) < 2 or len(neg) < 2:
        return None
    rng = np.random.default_rng(seed)
    diffs = []
    for _ in range(reps):
        p, n = rng.choice(pos, len(pos)), rng.choice(neg, len(neg))
        diffs.append(auroc(ours[p], ours[n]) - auroc(theirs[p], theirs[n]))
    return [round(float(v), 4) for v in np.percentile(diffs, [2.5, 97.5])]


def rounded(x, digits=4):
    """Floats rounded and NaN -> None, through dicts and lists: the JSON stays plain and diffable."""
    if isinstance(x, dict):
        return {k: rounded(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [rounded(v, digits) for v in x]
    if isinstance(x, (float, np.floating)):
        return None if math.isnan(x) else round(float(x), digits)
    if isinstance(x, np.integer):
        return int(x)
    return x


# ---------------------------------------------------------------------------------------------
# The model


class Model:
    """The ONNX model on 128 px uint8 crops, preprocessed exactly as train_au.to_input."""

    def __init__(self, path):
        import onnxruntime as ort
        import torch
        torch.set_num_threads(1)  # the machine is shared; a few thousand crops need no more
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        # The exported models have a fixed batch of 1; a symbolic first dimension takes chunks.
        self.batch = 64 if not isinstance(inp.shape[0], int) else inp.shape[0]

    def predict(self, crops, rows=None, chunk=256):
        """(n, 24) outputs for crops[rows] (all rows when None), read in chunks (crops may be a memmap)."""
        from train_au import to_input
        rows = np.arange(len(crops)) if rows is None else np.asarray(rows)
        out = np.empty((len(rows), len(AU_NAMES)), np.float32)
        for i in range(0, len(rows), chunk):
            x = to_input(np.ascontiguousarray(crops[rows[i:i + chunk]])).numpy()
            for j in range(0, len(x), self.batch):
                out[i + j:i + j + self.batch] = self.session.run(None, {self.input_name: x[j:j + self.batch]})[0]
        return out


def describe_model(path):
    data = path.read_bytes()
    return {"path": relative(path), "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def relative(path):
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


# ---------------------------------------------------------------------------------------------
# 1. Synthetic one-AU ramps


def missing(*paths):
    """A skip reason naming the files that are absent, or None when all are there."""
    absent = [relative(p) for p in paths if not Path(p).exists()]
    return f"missing {', '.join(absent)}" if absent else None


def ramp_scores(w, pred, k, ident):
    """One AU's ramp: r, per-identity r, output at weight 1 and 0, and every AU's response."""
    on, off = w >= ON_WEIGHT, w <= OFF_WEIGHT
    response = pred[on].mean(0) - pred[off].mean(0) if on.any() and off.any() else np.full(len(AU_NAMES), np.nan)
    per_identity = [pearson(w[ident == i], pred[ident == i, k]) for i in np.unique(ident)]
    defined = [r for r in per_identity if r is not None]
    others = [j for j in range(len(AU_NAMES)) if j != k]
    worst = max(others, key=lambda j: -np.inf if np.isnan(response[j]) else response[j])
    return {
        "frames": int(len(w)), "identities": len(per_identity),
        "frames_at_1": int(on.sum()), "frames_at_0": int(off.sum()),
        "r": pearson(w, pred[:, k]), "flat": bool(pred[:, k].std() < FLAT_STD),
        "r_identity_median": float(np.median(defined)) if defined else None,
        "identities_with_r": len(defined),
        "out_at_1": mean_or_none(pred[on, k]), "out_at_0": mean_or_none(pred[off, k]),
        "response": float(response[k]),
        "crosstalk": None if np.isnan(response[worst]) else float(response[worst]),
        "crosstalk_au": None if np.isnan(response[worst]) else AU_NAMES[worst],
    }


def meets_ramp_bar(s):
    """On the numbers as published (rounded), so that a reader checking the flag gets the same answer."""
    r, x = rounded(s["r"]), rounded(s["crosstalk"])
    return r is not None and r >= R_BAR and x is not None and x <= CROSSTALK_BAR


def label_check(labels, w, k):
    """How far the frames' exact labels are from 'this AU at the set weight, every other AU at 0':
    a ramp that is not one AU alone would make the crosstalk column meaningless."""
    others = np.delete(labels, k, axis=1)
    return {"max_abs_label_minus_weight": float(np.abs(labels[:, k] - w).max()),
            "max_other_label": float(others.max()) if others.size else 0.0}


RAMP_ARRAYS = ("labels", "ramp_au", "ramp_weight", "identity")


def synthetic_ramps(model, synth_dir):
    crops_path, meta_path = synth_dir / "crops.npy", synth_dir / "meta.npz"
    reason = missing(crops_path, meta_path)
    if reason:
        return {"skipped": f"{reason} (the held-out synthetic ramps: made by the synthetic-face pipeline, models/au/synth/)"}
    meta = np.load(meta_path)
    absent = [k for k in RAMP_ARRAYS if k not in meta.files]
    if absent:
        return {"skipped": f"{relative(meta_path)} lacks {', '.join(absent)}"}
    crops = np.load(crops_path, mmap_mode="r")
    ramp_au, weight, ident = meta["ramp_au"], meta["ramp_weight"].astype(np.float64), meta["identity"]
    pred = model.predict(crops)
    per_au = {}
    for k, name in enumerate(AU_NAMES):
        rows = np.flatnonzero(ramp_au == k)
        if not len(rows):
            per_au[name] = {"frames": 0, "pass": False, "why": "no ramp of this AU in the set"}
            continue
        s = ramp_scores(weight[rows], pred[rows], k, ident[rows])
        s["labels"] = label_check(meta["labels"][rows], weight[rows], k)
        s["pass"] = meets_ramp_bar(s)
        per_au[name] = s
    passed = [n for n, s in per_au.items() if s["pass"]]
    return {
        "source": relative(synth_dir),
        "definition": "per AU, on the frames whose ramp drives it (identities pooled): r = Pearson(set weight, "
                      f"output of that AU), null where the output's std < {FLAT_STD}; out_at_1 / out_at_0 = mean "
                      f"output at weight >= {ON_WEIGHT} / at weight 0; response = out_at_1 - out_at_0 of any AU; "
                      "crosstalk = the largest response among the other 23 AUs (crosstalk_au: which)",
        "bar": {"r_min": R_BAR, "crosstalk_max": CROSSTALK_BAR},
        "frames": int(len(weight)), "identities": int(len(np.unique(ident))),
        "passed": len(passed), "failed": [n for n in AU_NAMES if n not in passed],
        "per_au": per_au,
    }


# ---------------------------------------------------------------------------------------------
# The AU data set (.cache/au): crops, teacher labels and the split


def load_au_dataset(cache):
    """splits.load's arrays plus a 'split' column, or a skip reason (str) while it is absent or stale."""
    reason = missing(cache / "crops.npy", cache / "meta.npz", cache / "splits.json")
    if reason:
        return f"{reason}: run python3 models/au/build_dataset.py && python3 models/au/splits.py"
    from splits import load
    try:
        d = load(cache)
    except SystemExit as e:  # splits.json of another build of meta.npz
        return str(e)
    if len(d["crops"]) != len(d["meta"]["labels"]):
        return "crops.npy and meta.npz have different row counts (a build in progress?)"
    split = np.full(len(d["crops"]), "", dtype=object)
    split[d["train"]], split[d["val"]] = "train", "val"
    return {"crops": d["crops"], "meta": d["meta"], "split": split, "train": d["train"], "val": d["val"]}


class Predictions:
    """Our outputs on the data set's rows, computed once for all the sections that need them."""

    def __init__(self, model, data, rows):
        self.rows = np.unique(rows)
        self.table = np.full((len(data["crops"]), len(AU_NAMES)), np.nan, np.float32)
        self.table[self.rows] = model.predict(data["crops"], self.rows)

    def __getitem__(self, rows):
        out = self.table[rows]
        assert not np.isnan(out).any(), "a row that was not predicted"
        return out


# ---------------------------------------------------------------------------------------------
# 2. Expression photos: AUROC vs neutral


# (our AU or AU pair, emotion): which AU should rise on which expression (issue 12).
EXPRESSION_TESTS = (
    ("eyeWide", ("eyeWideLeft", "eyeWideRight"), "surprise"),
    ("eyeWide", ("eyeWideLeft", "eyeWideRight"), "fear"),
    ("noseSneer", ("noseSneer",), "disgust"),
    ("mouthUpperUp", ("mouthUpperUp",), "disgust"),
    ("mouthFrown", ("mouthFrown",), "sadness"),
)
NEUTRAL = "neutral"  # the spelling in faces/expressions/labels.csv


def expression_rows(data):
    return np.flatnonzero(data["meta"]["source"] == "expr")


def au_score(values, aus):
    return values[:, [AU_INDEX[a] for a in aus]].mean(1)


def auroc_vs_neutral(ours, teacher, is_pos):
    """Both systems on the same photos: AUROC, mean rise over neutral, and the paired interval."""
    def one(score):
        return {"auroc": auroc(score[is_pos], score[~is_pos]),
                "mean_rise": float(score[is_pos].mean() - score[~is_pos].mean())}
    return {"n_emotion": int(is_pos.sum()), "n_neutral": int((~is_pos).sum()),
            "ours": one(ours), "mediapipe": one(teacher),
            "ours_minus_mediapipe_ci95": paired_auroc_diff_ci(ours, teacher, is_pos)}


def expression_auroc(data, pred, rows=None):
    """rows: the expression photos to score (default: all of them)."""
    rows = expression_rows(data) if rows is None else rows
    if not len(rows):
        return {"skipped": "no expression photos (source == 'expr') in .cache/au/meta.npz"}
    emotion, split = data["meta"]["emotion"][rows], data["split"][rows]
    ours, teacher = pred[rows], data["meta"]["labels"][rows].astype(np.float32)
    subsets = {"val": split == "val", "all": np.ones(len(rows), bool)}
    tests = []
    for label, aus, emo in EXPRESSION_TESTS:
        entry = {"au": label, "aus": list(aus), "emotion": emo}
        for name, keep in subsets.items():
            m = keep & np.isin(emotion, [emo, NEUTRAL])
            entry[name] = auroc_vs_neutral(au_score(ours[m], aus), au_score(teacher[m], aus), emotion[m] == emo)
        tests.append(entry)
    counts = {name: {e: int(((emotion == e) & keep).sum()) for e in sorted(set(emotion))} for name, keep in subsets.items()}
    return {
        "photos": "../shared/data/faces/expressions (labels.csv), the crops of .cache/au (source 'expr')",
        "definition": "AUROC of the AU's output (mean of Left and Right for eyeWide) on the emotion's photos vs the "
                      "neutral photos; mean_rise = mean on the emotion - mean on neutral; ci95 = paired bootstrap "
                      "(1000 draws, seed 0) of AUROC ours - AUROC MediaPipe",
        "note": "mediapipe = the teacher's labels (MediaPipe Face Landmarker on the same photo, mapped to our AUs). "
                "'val' photos are identity groups held out of training; 'all' includes the train split, which the "
                "model was trained on (against the teacher's labels). The teacher never moves noseSneer and "
                "barely mouthFrown, so a model distilled from it alone never had a signal for them.",
        "emotion_counts": counts,
        "tests": tests,
    }


# ---------------------------------------------------------------------------------------------
# 3. Against the teacher on the validation split (no regression)


def rows_fingerprint(rows):
    """sha1 of the row indices: two eval files compare only if they measured the same rows."""
    return hashlib.sha1(np.asarray(rows, np.int64).tobytes()).hexdigest()[:16]


def teacher_rows(data, rows):
    """The rows whose labels are the teacher's: the real sources of build_dataset (rows of another
    label source, should the data set gain one, are not a loss 'against the teacher')."""
    from build_dataset import SOURCES
    return rows[np.isin(data["meta"]["source"][rows], SOURCES)]


def teacher_validation(data, pred):
    from train_au import metrics
    labels = data["meta"]["labels"].astype(np.float32)
    va, tr = teacher_rows(data, data["val"]), teacher_rows(data, data["train"])
    y, p = labels[va], pred[va]
    with np.errstate(invalid="ignore"):  # metrics' r of a constant output is NaN (-> null), not an error
        m = metrics(p, y, labels[tr].mean(0))
    moved = [n for n in AU_NAMES if m["per_au"][n]["teacher_std"] > TEACHER_MOVES_STD]  # the std as published
    cols = [AU_INDEX[n] for n in moved]
    by_source = {}
    for s in np.unique(data["meta"]["source"][va]):
        keep = data["meta"]["source"][va] == s
        by_source[str(s)] = {"count": int(keep.sum()), "loss_sum_sq": float(((p[keep] - y[keep]) ** 2).sum(1).mean())}
    return {
        "definition": "train_au.metrics: loss = mean over validation crops of the sum over AUs of (ours - teacher)^2; "
                      f"moved_aus = the AUs whose teacher std on validation > {TEACHER_MOVES_STD}; "
                      "loss_sum_sq_moved = the same sum over those AUs only",
        "count": m["count"], "rows_sha1": rows_fingerprint(va), "val_rows_not_teacher": int(len(data["val"]) - len(va)),
        "loss_sum_sq": m["loss_sum_sq"], "baseline_train_mean_loss": m["baseline_train_mean_loss"],
        "moved_aus": moved, "loss_sum_sq_moved": float(((p[:, cols] - y[:, cols]) ** 2).sum(1).mean()),
        "by_source": by_source, "per_au": m["per_au"],
    }


# ---------------------------------------------------------------------------------------------
# 4. The AU response benchmark on rendered avatars (../shared/tools/au_response)


RESPONSE_FIELDS = {"verdict": "verdict", "r": "r", "response": "resp", "crosstalk": "xtalk", "crosstalk_au": "xtalk_au"}
DEFAULT_MODEL = ROOT / "models" / "au24.int8.onnx"  # what `aumotion track` loads, so what run.sh measured


def response_of(scores):
    return {ours_name: scores.get(theirs) for ours_name, theirs in RESPONSE_FIELDS.items()}


def verdict_counts(per_au, system):
    counts = {}
    for entry in per_au.values():
        if system in entry:
            counts[entry[system]["verdict"]] = counts.get(entry[system]["verdict"], 0) + 1
    return counts


def tracks_predate_model(root):
    """True when the tracks of 'ours' are older than the model `aumotion track` loads: run.sh ran on
    another model, and its numbers are not this checkout's."""
    tracks = list((root / "tracks" / "ours").glob("*.json"))
    if not tracks or not DEFAULT_MODEL.exists():
        return None
    return max(t.stat().st_mtime for t in tracks) < DEFAULT_MODEL.stat().st_mtime


def au_response(root):
    if root is None:
        return {"skipped": "no --au-response DIR given (the folder of ../shared/tools/au_response/run.sh --out DIR)"}
    reason = missing(root / "results.json")
    if reason:
        return {"skipped": f"{reason}: run ../shared/tools/au_response/run.sh --out {root}"}
    res = json.loads((root / "results.json").read_text())
    avatars = {}
    for avatar, entry in res["avatars"].items():
        per_au = {au: {s: response_of(v) for s, v in entry["aus"][au].items()} for au in AU_NAMES if au in entry["aus"]}
        systems = sorted({s for e in per_au.values() for s in e})
        counts = {s: verdict_counts(per_au, s) for s in systems}
        neutral = {s: {"max_mean": v.get("max_mean"), "max_mean_au": v.get("max_mean_au")} for s, v in entry.get("neutral", {}).items()}
        avatars[avatar] = {"yes": {s: c.get("yes", 0) for s, c in counts.items()}, "verdicts": counts,
                           "neutral_false_activation": neutral, "per_au": per_au}
    return {
        "source": relative(root / "results.json"),
        "criteria": res.get("criteria"),
        "note": "ours = what `aumotion track` output when run.sh ran: the checkout's default model "
                f"({relative(DEFAULT_MODEL)}) at that time, not necessarily --model",
        "tracks_older_than_default_model": tracks_predate_model(root),
        "avatars": avatars,
    }


# ---------------------------------------------------------------------------------------------
# 5. Curves on the liveportrait driving clips (deliberate expressions)


CURVE_AUS = ("noseSneer", "cheekPuff", "mouthFrown", "jawLeft", "jawRight", "jawForward", "mouthPucker")
CURVE_CLIP_PREFIX = "liveportrait_driving--"
PLOTTED_CLIPS = 4


def clip_frames(data):
    """{clip: its dataset rows in frame order} for the liveportrait driving clips."""
    meta = data["meta"]
    rows = np.flatnonzero((meta["source"] == "video") & np.char.startswith(meta["clip"].astype(str), CURVE_CLIP_PREFIX))
    clips = {}
    for c in sorted(set(meta["clip"][rows])):
        r = rows[meta["clip"][rows] == c]
        clips[str(c)] = r[np.argsort(meta["frame"][r])]
    return clips


def peak_stats(x):
    return {"max": float(x.max()), "p95": float(np.percentile(x, 95))}


def curve_difference(per_au):
    """How far ours and MediaPipe's curves are apart on a clip: the sum over AUs of |p95 ours - p95 MP|."""
    return sum(abs(v["ours"]["p95"] - v["mediapipe"]["p95"]) for v in per_au.values())


def clip_curves(data, pred, plot_path):
    clips = clip_frames(data)
    if not clips:
        return {"skipped": f"no '{CURVE_CLIP_PREFIX}*' clip rows (source 'video') in .cache/au/meta.npz"}
    labels = data["meta"]["labels"]
    per_clip = {}
    for clip, rows in clips.items():
        ours, mp = pred[rows], labels[rows]
        per_au = {au: {"ours": peak_stats(ours[:, AU_INDEX[au]]), "mediapipe": peak_stats(mp[:, AU_INDEX[au]])} for au in CURVE_AUS}
        per_clip[clip] = {"frames": int(len(rows)), "split": str(data["split"][rows[0]]), "per_au": per_au,
                          "difference": curve_difference(per_au)}
    plotted = sorted(per_clip, key=lambda c: -per_clip[c]["difference"])[:PLOTTED_CLIPS]
    draw_curves(plot_path, {f"{c.replace(CURVE_CLIP_PREFIX, 'liveportrait ')} ({per_clip[c]['split']}, {per_clip[c]['frames']} frames)":
                            (data["meta"]["frame"][clips[c]], pred[clips[c]], labels[clips[c]]) for c in plotted})
    return {
        "definition": "per clip and AU, over the frames in the data set (both systems found the face): max and 95th "
                      "percentile of our output and of MediaPipe's; difference = sum over the AUs of |p95 ours - p95 MP| "
                      "(the plot shows the clips where it is largest)",
        "note": "'split' says whether the clip was held out (val) or trained on (train, against the teacher's labels)",
        "aus": list(CURVE_AUS), "plot": relative(plot_path), "plotted_clips": plotted, "clips": per_clip,
    }


OURS_COLOUR, MP_COLOUR = (31, 119, 180), (255, 127, 14)


def draw_curves(path, clips):
    """One row per AU, one column per clip ({caption: (frames, ours, mediapipe)}): our output (blue) and
    MediaPipe's (orange) on a fixed 0..1 scale, so a flat line reads as what an avatar would show."""
    from PIL import Image, ImageDraw, ImageFont
    panel_w, panel_h, left, top, gap = 320, 70, 110, 40, 8
    cols = list(clips)
    img = Image.new("RGB", (left + len(cols) * (panel_w + gap), top + len(CURVE_AUS) * (panel_h + gap) + 24), "white")
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default(12)
    d.text((4, 4), "ours (blue) vs MediaPipe (orange), AU output 0..1 over the clip's frames", fill="black", font=font)
    for c, caption in enumerate(cols):
        frames, ours, mp = clips[caption]
        x0 = left + c * (panel_w + gap)
        d.text((x0, top - 16), caption, fill="black", font=font)
        for a, au in enumerate(CURVE_AUS):
            y0 = top + a * (panel_h + gap)
            if c == 0:
                d.text((4, y0 + panel_h // 2 - 6), au, fill="black", font=font)
            d.rectangle([x0, y0, x0 + panel_w, y0 + panel_h], outline=(180, 180, 180))
            for series, colour in ((mp, MP_COLOUR), (ours, OURS_COLOUR)):
                draw_series(d, frames, series[:, AU_INDEX[au]], (x0, y0, panel_w, panel_h), colour)
            # The maxima in numbers: on a 0..1 scale a dead AU and a faint one both look flat.
            k = AU_INDEX[au]
            d.text((x0 + panel_w - 4, y0 + 3), f"max {ours[:, k].max():.3f}", fill=OURS_COLOUR, font=font, anchor="ra")
            d.text((x0 + panel_w - 4, y0 + 17), f"max {mp[:, k].max():.3f}", fill=MP_COLOUR, font=font, anchor="ra")
    d.text((4, img.height - 18), "generated by models/au/evaluate.py (models/au24.eval.json: clip_curves)", fill=(90, 90, 90), font=font)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    img.save(path, optimize=True)


def draw_series(d, frames, values, box, colour):
    """A polyline, broken where frames are missing (the face was not found in both systems)."""
    x0, y0, w, h = box
    span = max(1, frames.max() - frames.min())
    xy = [(x0 + w * (f - frames.min()) / span, y0 + h * (1 - min(1.0, max(0.0, v)))) for f, v in zip(frames, values)]
    breaks = np.flatnonzero(np.diff(frames) != 1) + 1
    for seg in np.split(np.arange(len(xy)), breaks):
        if len(seg) > 1:
            d.line([xy[i] for i in seg], fill=colour, width=1)


# ---------------------------------------------------------------------------------------------


def dataset_sections(model, cache, plot_path):
    data = load_au_dataset(cache)
    if isinstance(data, str):
        return {k: {"skipped": data} for k in ("expression_auroc", "teacher_validation", "clip_curves")}
    needed = np.concatenate([expression_rows(data), teacher_rows(data, data["val"]), *clip_frames(data).values()])
    pred = Predictions(model, data, needed)
    return {"expression_auroc": expression_auroc(data, pred), "teacher_validation": teacher_validation(data, pred),
            "clip_curves": clip_curves(data, pred, plot_path)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=str(DEFAULT_MODEL))
    ap.add_argument("--out", default=str(ROOT / "models" / "au24.eval.json"))
    ap.add_argument("--au-response", default=None, help="the --out folder of ../shared/tools/au_response/run.sh")
    ap.add_argument("--cache", default=str(CACHE), help="the AU data set (build_dataset.py + splits.py)")
    ap.add_argument("--synth", default=str(CACHE / "synth" / "val"), help="held-out synthetic ramps: crops.npy + meta.npz")
    ap.add_argument("--plot", default=str(ROOT / "docs" / "au_curves.png"))
    args = ap.parse_args()
    t0 = time.time()
    model_path = Path(args.model).resolve()
    model = Model(model_path)
    out = {
        "generated_by": "python3 models/au/evaluate.py" + "".join(f" {a}" for a in sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "model": describe_model(model_path),
        "synthetic_ramps": synthetic_ramps(model, Path(args.synth)),
        **dataset_sections(model, Path(args.cache), Path(args.plot)),
        "au_response": au_response(Path(args.au_response) if args.au_response else None),
    }
    out["seconds"] = round(time.time() - t0)
    Path(args.out).write_text(json.dumps(rounded(out), indent=1, allow_nan=False) + "\n")
    print(summary(out))
    print(f"wrote {relative(args.out)}")


def summary(out):
    """A few lines for the terminal: what was measured and the headline numbers."""
    lines = []
    for key in ("synthetic_ramps", "expression_auroc", "teacher_validation", "au_response", "clip_curves"):
        sec = out[key]
        if "skipped" in sec:
            lines.append(f"{key}: skipped ({sec['skipped']})")
        elif key == "synthetic_ramps":
            lines.append(f"{key}: {sec['passed']}/24 pass (r >= {R_BAR}, crosstalk <= {CROSSTALK_BAR}); fail: {', '.join(sec['failed']) or '-'}")
        elif key == "expression_auroc":
            lines += [f"{key}: {t['au']} for {t['emotion']}: ours {fmt(t[s]['ours']['auroc'])} vs MediaPipe "
                      f"{fmt(t[s]['mediapipe']['auroc'])} ({s}, n {t[s]['n_emotion']}/{t[s]['n_neutral']})" for t in sec["tests"] for s in ("val", "all")]
        elif key == "teacher_validation":
            lines.append(f"{key}: loss {sec['loss_sum_sq']:.4f} (all 24), {sec['loss_sum_sq_moved']:.4f} on the {len(sec['moved_aus'])} moved AUs, n {sec['count']}")
        elif key == "au_response":
            lines += [f"{key}: {av}: yes {a['yes']}" for av, a in sec["avatars"].items()]
        else:
            lines.append(f"{key}: {len(sec['clips'])} clips; plotted {', '.join(sec['plotted_clips'])} -> {sec['plot']}")
    return "\n".join(lines)


def fmt(v):
    return "n/a" if v is None else f"{v:.3f}"


if __name__ == "__main__":
    main()
