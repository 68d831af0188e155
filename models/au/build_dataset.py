"""Builds the AU regressor's training data: aligned 128x128 face crops with teacher AU labels.

For every photo (UTKFace, expressions, 300-W train/val) and every frame of every clip in
../shared/data, two models look at the same image:

  * the TEACHER, MediaPipe Face Landmarker (teacher.py): 52 blendshapes -> our 24 AUs (aus.py),
    plus its head pose (yaw/pitch/roll in degrees, the convention of wasm/src/epnp.hpp, derived
    from its facial transformation matrix; see teacher.py and DATASET.md);
  * OUR TRACKER, the native build of the runtime (tracker.py: detector -> SDM -> EPnP), whose 68
    landmarks give the runtime's aligned crop (models/tools/native.py crop_face, size 128).

A sample is kept when both find a face and it is the same face (landmark box centres closer than
0.25 of our box size, sizes within a factor 1.6; on 300-W also both within that of the
hand-marked landmarks, which rejects AFW's second faces). Photos are tracked one by one (tracker
reset per photo, teacher in IMAGE mode); clips frame by frame in order (tracker reset and a fresh
teacher in VIDEO mode per clip, timestamps = index / fps).

Photos are padded by 25% of their long side on every side (edge replication) before our
tracker sees them: UTKFace and the expression photos are tight face crops in which the frontal
Viola-Jones detector often finds nothing (UTKFace: 57% of faces found unpadded, 96% padded;
2x upsampling gains nothing: 62%, or 97% with padding). The landmarks are mapped back to the
original photo and the crop is taken from the original (the crop clamps at the border, which
is what edge replication shows, so the crop is the same). The teacher sees the original photo.
The detector's max input side is raised to the (padded) image's long side, for photos and clips.

Outputs, in .cache/au/ (git-ignored):
  crops.npy      uint8   (N, 128, 128, 3)  RGB aligned crops (np.load(..., mmap_mode="r"))
  meta.npz       per-sample arrays (row i matches crops[i]); see DATASET.md for the full list:
                 labels (N,24) f32, blendshapes (N,52) f32, teacher_ypr (N,3) f32,
                 landmarks (N,68,2) f32 (our tracker, original-frame pixels), confidence (N,) f32,
                 our_ypr (N,3) f32, source (N,) str, group (N,) str, path (N,) str,
                 clip (N,) str, frame (N,) i32, image_wh (N,2) i32, emotion (N,) str,
                 au_names (24,), blendshape_names (52,)
  build_log.json counts per source (kept / dropped and why), timing, options

    python3 models/au/build_dataset.py                 # everything (~7 min on 2 cores)
    python3 models/au/build_dataset.py --limit 40      # quick run: 40 photos per set, 40 frames per clip
"""
import argparse
import csv
import json
import multiprocessing as mp
import os
import re
import sys
import time
from collections import Counter, OrderedDict
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tools"))

ROOT = HERE.parents[1]
DATA = ROOT.parent / "shared" / "data"
OUT = ROOT / ".cache" / "au"
CROP = 128
PAD = 0.25           # photo padding, fraction of the long side, each side
MATCH_DIST = 0.25    # max centre distance / our landmark box size
MATCH_SCALE = 1.6    # max size ratio
SOURCES = ("utk", "expr", "lm_train", "lm_val", "video")

# Identity groups of the clips (several clips show the same person); any clip not listed is its
# own group "video:<clip>". Checked by eye on a frame of every clip. Where two clips only might be
# the same person, they are grouped (a leak costs more than a group).
CLIP_GROUPS = {
    # the same studio and grey backdrop; d5 and d18 look like the same man, d2 may be him too
    "liveportrait_driving--d2": "person:lp_grey_man",
    "liveportrait_driving--d5": "person:lp_grey_man",
    "liveportrait_driving--d18": "person:lp_grey_man",
    # a young man with glasses in both; possibly the same person
    "liveportrait_driving--d9": "person:lp_glasses_man",
    "liveportrait_driving--d13": "person:lp_glasses_man",
    "spectre_mead--M003_level_1_disgusted_015": "person:mead_M003",
    "spectre_mead--M003_level_1_happy_024": "person:mead_M003",
    "pyfeat_testdata--face_noface": "person:pyfeat_man",
    "pyfeat_testdata--noface_face": "person:pyfeat_man",
    "pyfeat_testdata--single_face": "person:pyfeat_man",
    # Alexandria Ocasio-Cortez, the same footage in three repositories
    "sadtalker_ref--WDA_AlexandriaOcasioCortez_000": "person:aoc",
    "vexpress_real_hdtf--short_case_AOC": "person:aoc",
    "videoretalking_face--3": "person:aoc",
}

_LFW_NAME = re.compile(r"^(.+?)_(\d+)$")


def photo_group(kind, stem):
    """Identity group of a photo: each its own, except 300-W (one group per set) and the
    expression photos named after a person (LFW style `First_Last_0003`: one group per name)."""
    if kind in ("lm_train", "lm_val"):
        return kind
    if kind == "expr":
        m = _LFW_NAME.match(stem)
        if m:
            return "expr:" + m.group(1)
    return f"{kind}:{stem}"


def clip_group(clip):
    return CLIP_GROUPS.get(clip, "video:" + clip)


# ----------------------------------------------------------------------------------------------
# Worker side (one tracker and one IMAGE-mode teacher per process)

_W = {}


def _init_worker(sdm, core):
    os.environ.setdefault("GLOG_minloglevel", "2")
    os.environ["AUMOTION_NATIVE_LIB"] = core  # before tracker imports native, which loads it
    from tracker import Tracker
    from teacher import Teacher
    _W["tracker"] = Tracker(sdm=sdm)
    _W["teacher"] = Teacher(video=False)


def _box(pts):
    lo, hi = pts.min(0), pts.max(0)
    return (lo + hi) / 2, float(np.sqrt(max((hi - lo).prod(), 1e-6)))


def same_face(a, b):
    """Do landmark sets a (68x2, ours) and b (any n x 2) lie on the same face?"""
    ca, sa = _box(a)
    cb, sb = _box(b)
    return bool(np.linalg.norm(ca - cb) < MATCH_DIST * sa and 1 / MATCH_SCALE < sb / sa < MATCH_SCALE)


class _Acc:
    def __init__(self):
        self.cols = {k: [] for k in ("crops", "blendshapes", "teacher_ypr", "landmarks", "confidence",
                                     "our_ypr", "path", "clip", "frame", "image_wh", "emotion", "group", "source")}
        self.stats = Counter()

    def add(self, **kw):
        for k, v in kw.items():
            self.cols[k].append(v)

    def result(self):
        n = len(self.cols["crops"])
        out = {"n": n, "stats": dict(self.stats)}
        if n:
            out["crops"] = np.stack(self.cols["crops"])
            for k in ("blendshapes", "teacher_ypr", "landmarks", "confidence", "our_ypr"):
                out[k] = np.asarray(self.cols[k], np.float32)
            out["frame"] = np.asarray(self.cols["frame"], np.int32)
            out["image_wh"] = np.asarray(self.cols["image_wh"], np.int32).reshape(n, 2)
            for k in ("path", "clip", "emotion", "group", "source"):
                out[k] = list(self.cols[k])
        return out


def _track_photo(tracker, rgba):
    from tracker import OPT_DET_MAX_SIDE
    h, w = rgba.shape[:2]
    p = int(round(PAD * max(h, w)))
    padded = np.pad(rgba, ((p, p), (p, p), (0, 0)), mode="edge")
    tracker.set_option(OPT_DET_MAX_SIDE, max(320, max(padded.shape[:2])))
    tracker.reset()
    r = tracker.process(padded)
    if r is not None:
        r.landmarks = r.landmarks - np.float32(p)
    return r


def process_photos(task):
    """task = (kind, [(relpath, emotion), ...]) -> accumulated samples of these photos."""
    import native
    from media import read_photo_rgba
    from landmarks import read_pts  # models/tools/landmarks.py (iBUG .pts, 1-indexed -> pixels)
    kind, items = task
    tracker, teacher = _W["tracker"], _W["teacher"]
    acc = _Acc()
    for rel, emotion in items:
        acc.stats["total"] += 1
        path = DATA / rel
        try:
            rgba = read_photo_rgba(path)
        except Exception:
            acc.stats["unreadable"] += 1
            continue
        h, w = rgba.shape[:2]
        t = teacher(rgba[..., :3])
        r = _track_photo(tracker, rgba)
        reason = drop_reason(t, r)
        if reason:
            acc.stats[reason] += 1
            continue
        pts = path.with_suffix(".pts")
        gt = read_pts(pts) if kind.startswith("lm_") and pts.exists() else None
        if gt is not None and not (same_face(gt, r.landmarks) and same_face(gt, t.landmarks)):
            acc.stats["drop_not_the_marked_face"] += 1
            continue
        if gt is not None:
            iod = np.linalg.norm(gt[36:42].mean(0) - gt[42:48].mean(0))
            acc.stats["nme_sum_x1e4"] += int(1e4 * np.linalg.norm(r.landmarks - gt, axis=1).mean() / iod)
        crop = native.crop_face(rgba, r.landmarks, CROP)
        acc.stats["kept"] += 1
        acc.add(crops=crop, blendshapes=t.blendshapes, teacher_ypr=t.yaw_pitch_roll, landmarks=r.landmarks,
                confidence=r.confidence, our_ypr=r.yaw_pitch_roll, path=rel, clip="", frame=-1,
                image_wh=(w, h), emotion=emotion, group=photo_group(kind, path.stem), source=kind)
    out = acc.result()
    out["teacher_names"] = teacher.names
    return out


def drop_reason(teacher_result, tracker_result):
    """Why a sample is unusable (a build_log counter name), or None to keep it."""
    if teacher_result is None and tracker_result is None:
        return "drop_both_no_face"
    if teacher_result is None:
        return "drop_teacher_no_face"
    if tracker_result is None:
        return "drop_tracker_no_face"
    if not same_face(tracker_result.landmarks, teacher_result.landmarks):
        return "drop_different_faces"
    return None


def process_clip(task):
    """task = (relpath, frame_limit) -> accumulated samples of every frame of the clip."""
    import native
    from media import iter_video_rgba, probe
    from teacher import Teacher
    from tracker import OPT_DET_MAX_SIDE
    rel, limit = task
    path = DATA / rel
    clip = path.stem
    tracker = _W["tracker"]
    w, h, _ = probe(path)
    tracker.set_option(OPT_DET_MAX_SIDE, max(320, w, h))
    tracker.reset()
    teacher = Teacher(video=True)
    acc = _Acc()
    try:
        for i, ts, rgba in iter_video_rgba(path, max_frames=limit or None):
            acc.stats["total"] += 1
            r = tracker.process(rgba)        # every frame, so tracking state stays continuous
            t = teacher(rgba[..., :3], ts)
            reason = drop_reason(t, r)
            if reason:
                acc.stats[reason] += 1
                continue
            crop = native.crop_face(rgba, r.landmarks, CROP)
            acc.stats["kept"] += 1
            acc.add(crops=crop, blendshapes=t.blendshapes, teacher_ypr=t.yaw_pitch_roll, landmarks=r.landmarks,
                    confidence=r.confidence, our_ypr=r.yaw_pitch_roll, path=rel, clip=clip, frame=i,
                    image_wh=(w, h), emotion="", group=clip_group(clip), source="video")
    finally:
        names = teacher.names
        teacher.close()
    out = acc.result()
    out["teacher_names"] = names
    out["clip_name"] = clip
    return out


# ----------------------------------------------------------------------------------------------
# Main side


def list_tasks(limit, chunk):
    tasks = []  # (kind, payload); photo payloads are chunks of (relpath, emotion)
    emotions = {}
    labels = DATA / "faces" / "expressions" / "labels.csv"
    with open(labels) as f:
        for row in csv.DictReader(f):
            emotions.setdefault(row["image"], row["emotion"])  # 4 duplicate rows: keep the first
    sets = OrderedDict([
        ("utk", sorted((DATA / "faces" / "utkface").glob("*.jpg"))),
        ("expr", sorted((DATA / "faces" / "expressions").glob("*.jpg"))),
        ("lm_train", sorted((DATA / "landmarks" / "train").glob("*.jpg"))),
        ("lm_val", sorted((DATA / "landmarks" / "val").glob("*.jpg"))),
    ])
    clips = sorted((DATA / "videos").glob("*.mp4"))
    # Clips first, longest first, so the two workers end together.
    sizes = {c: c.stat().st_size for c in clips}
    for c in sorted(clips, key=lambda c: -sizes[c]):
        tasks.append(("video", (str(c.relative_to(DATA)), limit)))
    for kind, files in sets.items():
        files = files[:limit] if limit else files
        items = [(str(f.relative_to(DATA)), emotions.get(f.name, "") if kind == "expr" else "") for f in files]
        for i in range(0, len(items), chunk):
            tasks.append((kind, items[i:i + chunk]))
    return tasks


def _run(task):
    kind, payload = task
    t0 = time.time()
    out = process_clip(payload) if kind == "video" else process_photos((kind, payload))
    out["kind"] = kind
    out["seconds"] = time.time() - t0
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--limit", type=int, default=0, help="photos per set and frames per clip (0 = all)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--chunk", type=int, default=200, help="photos per task")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--sdm", default=None, help="SDM model file, tracked with today's core (default: the model and "
                    "core the shipped set was built with, tracker.DATASET_SDM_REVISION)")
    args = ap.parse_args()
    from aus import AU_NAMES, BLENDSHAPE_NAMES, blendshapes_to_aus
    from tracker import dataset_tracker
    sdm, core = dataset_tracker(args.sdm)

    if not DATA.is_dir():
        raise SystemExit(f"{DATA} not found: the data lives in ../shared/data")
    lib = ROOT / "build" / "native" / "libaumotion.so"
    if not lib.exists():
        raise SystemExit(f"{lib} is missing: run `bash wasm/build-native.sh` first")
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)

    tasks = list_tasks(args.limit, args.chunk)
    t_start = time.time()
    results = [None] * len(tasks)
    ctx = mp.get_context("spawn")  # MediaPipe starts threads: no fork after it is loaded
    done = 0
    with ctx.Pool(args.workers, initializer=_init_worker, initargs=(sdm, core)) as pool:
        for idx, res in pool.imap_unordered(_indexed, list(enumerate(tasks))):
            results[idx] = res
            done += 1
            what = res.get("clip_name") or f"{res['kind']} x{res['stats'].get('total', 0)}"
            print(f"[{done:3d}/{len(tasks)}] {time.time() - t_start:6.1f}s  {what:48s} kept "
                  f"{res['stats'].get('kept', 0):4d}/{res['stats'].get('total', 0):4d}  ({res['seconds']:.1f}s)",
                  flush=True)
    t_track = time.time() - t_start

    # Deterministic row order: photo sets in SOURCES order (files sorted), then clips by name.
    order = sorted(range(len(tasks)), key=lambda i: (SOURCES.index(tasks[i][0]),
                                                     tasks[i][1][0] if tasks[i][0] == "video" else "", i))
    parts = [results[i] for i in order if results[i]["n"]]
    names = next((r["teacher_names"] for r in results if r.get("teacher_names")), None)
    if names is not None and tuple(names) != BLENDSHAPE_NAMES:
        raise SystemExit(f"teacher blendshape order changed: {names}")
    N = sum(p["n"] for p in parts)
    crops = np.lib.format.open_memmap(out_dir / "crops.npy", mode="w+", dtype=np.uint8, shape=(N, CROP, CROP, 3))
    o = 0
    for p in parts:
        crops[o:o + p["n"]] = p["crops"]
        o += p["n"]
    crops.flush()
    del crops
    cat = {k: np.concatenate([p[k] for p in parts]) if N else np.zeros((0,))
           for k in ("blendshapes", "teacher_ypr", "landmarks", "confidence", "our_ypr", "frame", "image_wh")}
    strs = {k: np.array(sum((p[k] for p in parts), []), dtype=str) for k in ("source", "group", "path", "clip", "emotion")}
    labels = blendshapes_to_aus(cat["blendshapes"]) if N else np.zeros((0, 24), np.float32)
    np.savez(str(out_dir / "meta.npz"), labels=labels, **cat, **strs,
             au_names=np.array(AU_NAMES), blendshape_names=np.array(BLENDSHAPE_NAMES))

    # Per-source accounting.
    per_source = OrderedDict((s, Counter()) for s in SOURCES)
    per_clip = OrderedDict()
    secs = Counter()
    for (kind, payload), r in zip(tasks, results):
        per_source[kind].update(r["stats"])
        secs[kind] += r["seconds"]
        if kind == "video":
            per_clip[r["clip_name"]] = dict(r["stats"])
    for s, c in per_source.items():
        if s.startswith("lm_") and c.get("kept"):
            c["mean_nme_vs_hand_marked"] = round(c.pop("nme_sum_x1e4") / 1e4 / c["kept"], 4)
        c.pop("nme_sum_x1e4", None)
    log = {
        "samples": N,
        "per_source": {s: dict(c) for s, c in per_source.items()},
        "per_clip": per_clip,
        "seconds_total": round(time.time() - t_start, 1),
        "seconds_tracking_wall": round(t_track, 1),
        "worker_seconds_per_source": {k: round(v, 1) for k, v in secs.items()},
        "options": {"limit": args.limit, "workers": args.workers, "crop": CROP, "photo_pad": PAD,
                    "match_dist": MATCH_DIST, "match_scale": MATCH_SCALE},
    }
    (out_dir / "build_log.json").write_text(json.dumps(log, indent=1))

    print(f"\n{'source':9s} {'total':>6s} {'kept':>6s}  dropped (why)")
    for s, c in per_source.items():
        why = ", ".join(f"{k[5:]}={v}" for k, v in sorted(c.items()) if k.startswith("drop_"))
        extra = f"  NME {c['mean_nme_vs_hand_marked']}" if "mean_nme_vs_hand_marked" in c else ""
        print(f"{s:9s} {c.get('total', 0):6d} {c.get('kept', 0):6d}  {why}{extra}")
    print(f"\n{N} samples -> {out_dir}/crops.npy, meta.npz, build_log.json")
    print(f"wall {log['seconds_total']:.1f}s with {args.workers} workers; worker seconds per source: "
          f"{log['worker_seconds_per_source']}")


def _indexed(item):
    i, task = item
    return i, _run(task)


if __name__ == "__main__":
    main()
