#!/usr/bin/env python3
"""Evaluates the face detector against MediaPipe (its detector, via the Face Landmarker) and the Haar
cascade it replaces, on the same images; writes models/face_detector.metrics.json.

    python3 models/detector/evaluate_detector.py                    # all sets
    python3 models/detector/evaluate_detector.py --sets lm_val,lm_val_tight --no-haar

Needs ../shared/data, the teacher cache (models/detector/teacher_labels.py) and the native core
(bash wasm/build-native.sh) for the Haar path and the SDM gate.

Sets (all held out from training): lm_val (300-W LFPW-test 256 px crops), lm_val_tight (landmark box +
5 %, forehead cut), lm_val640 (crop scaled into a 640x480 frame), lm_val_small (face = 10 % of a 640x480
frame height, over a face-free frame), lm_val_rot (rolled +-30/45 deg), lm_val_dark / lm_val_tight_dark
(brightness x0.35, sensor noise, JPEG q35), lm_val_yaw (|yaw| > ~25 deg subset), expr / utk (evaluation
split), video (evaluation clips, every 4th frame; frames without a MediaPipe face count for false
positives only).

Ground truth: the 68-landmark box (hand labels on landmarks/val; elsewhere MediaPipe's mesh mapped to the
68 points, with the padded retry for tight crops). A detection hits a face when IoU >= 0.3, or its centre
lies in the face box and sqrt(area) ratio is within [0.5, 2] (the criterion of models/tools/eval_detector.py;
Haar's box is not the landmark box). Recall = faces hit; FP/image = detections hitting no face.
"SDM-gated": a detection counts only when the SDM fit from it passes the model's acquire threshold
(the tracker's rule), the fit started from the 68-landmark-box prior (ours, MediaPipe) or the detector
prior (Haar) as faceTracker.fitBox does, rotated by our roll estimate.
"""
import argparse
import json
import math
import struct
import sys
import time
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "tools"))
from common import ROOT, SHARED, load_labels, read_rgb, rolled_copy, tight_crop  # noqa: E402
from detector_runtime import (ACQUIRE_MIN_SCORE, CONFIDENT_FIT, ZOOM_OUT, OnnxDetector, acquire_starts_owned,  # noqa: E402
                              mirrored_start, refined_starts_owned)
from mp68 import mp_to_68, pick_face  # noqa: E402

MODEL = ROOT / "models" / "face_detector.onnx"
OUT = ROOT / "models" / "face_detector.metrics.json"
ALL_SETS = "lm_val,lm_val_tight,lm_val640,lm_val_small,lm_val_rot,lm_val_dark,lm_val_tight_dark,lm_val_yaw,expr,utk,video"


def box68(p):
    x0, y0 = p.min(0)
    x1, y1 = p.max(0)
    return [float(x0), float(y0), float(x1 - x0), float(y1 - y0)]


def iou(a, b):
    iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = iw * ih
    return inter / (a[2] * a[3] + b[2] * b[3] - inter + 1e-9)


def hits(det, gt):
    if iou(det, gt) >= 0.3:
        return True
    cx, cy = det[0] + det[2] / 2, det[1] + det[3] / 2
    inside = gt[0] <= cx <= gt[0] + gt[2] and gt[1] <= cy <= gt[1] + gt[3]
    r = math.sqrt(det[2] * det[3]) / max(1e-6, math.sqrt(gt[2] * gt[3]))
    return inside and 0.5 <= r <= 2.0


def degrade_dark(rgb, seed):
    rng = np.random.default_rng(seed)
    x = rgb.astype(np.float32) * 0.35
    x = x + rng.normal(0, 1, x.shape) * (2.0 + 1.2 * np.sqrt(x))   # read + shot noise
    x = np.clip(x, 0, 255).astype(np.uint8)
    ok, enc = cv2.imencode(".jpg", x[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 35])
    return cv2.imdecode(enc, cv2.IMREAD_COLOR)[..., ::-1].copy()


def yaw_proxy(p):
    """Approximate |yaw| in degrees from the nose tip's position between the jaw ends."""
    r = (p[30, 0] - p[0, 0]) / max(1e-6, p[16, 0] - p[0, 0])
    return math.degrees(math.asin(float(np.clip(2 * r - 1, -1, 1))))


def face_free_frame():
    cap = cv2.VideoCapture(str(SHARED / "videos" / "pyfeat_testdata--no_face.mp4"))
    ok, bgr = cap.read()
    cap.release()
    return cv2.resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), (640, 480))


def build_sets(names):
    """-> {set: [dict(rgb, gts=[box], pts=[68x2] or None, mp=cached MediaPipe faces or None)]}"""
    sets = {}
    val = load_labels("lm_val") if any(n.startswith("lm_val") for n in names) else []
    for it in val:
        it["rgb"] = read_rgb(it["path"])
    for name in names:
        items = []
        if name == "lm_val":
            items = [dict(rgb=it["rgb"], pts=[it["pts68"]], mp=it["mp"]) for it in val]
        elif name == "lm_val_yaw":
            items = [dict(rgb=it["rgb"], pts=[it["pts68"]], mp=it["mp"]) for it in val if abs(yaw_proxy(it["pts68"])) > 25]
        elif name in ("lm_val_tight", "lm_val_tight_dark"):
            for k, it in enumerate(val):
                crop, p = tight_crop(it["rgb"], it["pts68"])
                if name.endswith("dark"):
                    crop = degrade_dark(crop, k)
                items.append(dict(rgb=crop, pts=[p]))
        elif name == "lm_val_dark":
            items = [dict(rgb=degrade_dark(it["rgb"], k), pts=[it["pts68"]]) for k, it in enumerate(val)]
        elif name == "lm_val640":
            for it in val:
                s = 480.0 / it["rgb"].shape[0]
                big = cv2.resize(it["rgb"], (480, 480), interpolation=cv2.INTER_LINEAR)
                frame = cv2.copyMakeBorder(big, 0, 0, 80, 80, cv2.BORDER_CONSTANT, value=(90, 90, 90))
                p = (it["pts68"] + 0.5) * s - 0.5 + np.array([80, 0], np.float32)
                items.append(dict(rgb=frame, pts=[p]))
        elif name == "lm_val_small":
            bg = face_free_frame()
            rng = np.random.default_rng(1)
            for it in val:
                p = it["pts68"]
                h68 = p[:, 1].max() - p[:, 1].min()
                s = 48.0 / h68                    # 68-point box = 10 % of 480
                small = cv2.resize(it["rgb"], None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
                frame = bg.copy()
                oy, ox = int(rng.uniform(0, 480 - small.shape[0])), int(rng.uniform(0, 640 - small.shape[1]))
                frame[oy:oy + small.shape[0], ox:ox + small.shape[1]] = small
                items.append(dict(rgb=frame, pts=[(p + 0.5) * s - 0.5 + np.array([ox, oy], np.float32)]))
        elif name == "lm_val_rot":
            for k, it in enumerate(val):
                ang = [30, -30, 45, -45][k % 4]
                img, p = rolled_copy(it["rgb"], it["pts68"], ang)
                items.append(dict(rgb=img, pts=[p], roll=ang))
        elif name in ("expr", "utk", "video"):
            lab = [it for it in load_labels(name) if it["split"] == "eval"]
            cache = {}
            for it in lab:
                if name == "video":
                    if it["path"] not in cache:
                        cap = cv2.VideoCapture(it["path"])
                        fr = []
                        while True:
                            ok, bgr = cap.read()
                            if not ok:
                                break
                            fr.append(bgr)
                        cap.release()
                        cache = {it["path"]: fr}
                    rgb = cv2.cvtColor(cache[it["path"]][it["frame"]], cv2.COLOR_BGR2RGB)
                    gts = [mp_to_68(m) for m in it["mp"]]       # video: MediaPipe is the reference
                else:
                    rgb = read_rgb(it["path"])
                    gts = [mp_to_68(m) for m in it["teacher"]]
                    if not gts:
                        continue                               # no label at all: excluded (counted)
                items.append(dict(rgb=rgb, pts=gts, mp=it["mp"], clip=Path(it["path"]).stem if name == "video" else None))
        else:
            raise SystemExit(f"unknown set {name}")
        for d in items:
            d["gts"] = [box68(p) for p in d["pts"]]
        sets[name] = items
    return sets


class SdmGate:
    def __init__(self):
        import native
        from train_sdm import acquire_fit, parse_model, place_in_box, rolled_start
        self.acquire_fit, self.rolled_start = acquire_fit, rolled_start
        data = (ROOT / "models" / "sdm68.bin").read_bytes()
        self.mean, self.priors, _ = parse_model(data)
        off = len(data) - 4 - 68 * 128 * 4 - 16
        self.threshold = struct.unpack_from("<ffff", data, off)[3]
        self.model = native.Model(data)
        self.place = place_in_box
        self.native = native

    def init(self, box, prior, roll=0.0, upright=None):
        """Our detections give their upright 68-point box and roll (FaceTracker::initialFromRolledBox);
        Haar's box is upright."""
        if upright is not None:
            return self.rolled_start(self.mean, np.array(upright, np.float32), roll, self.priors[prior])
        return self.place(self.mean, np.array(box, np.float32), self.priors[prior])

    def fit(self, gray, box, prior=0, roll=0.0, upright=None):
        """SDM fit from a box and its refits, as FaceTracker::acquireFrom does for our detections and
        Haar's alike (train_sdm.acquire_fit)."""
        shape, conf, _ = self.acquire_fit(self.model, self.mean, gray, self.init(box, prior, roll, upright))
        return shape, conf


def gate_starts(gate, gray, W, H, owned, prior):
    """The SDM gate over ((box, roll), detection) starts in order (acquire_starts_owned()'s shape), as
    FaceTracker.acquire (ours: each box is the upright one, prior 0) or process() (Haar: prior 1) tries
    them, with FaceTracker::acquireFrom's refits: a detection is accepted when one of its starts passes.
    -> [(68-point box, shape, confidence)]"""
    gated, done = [], set()
    for (b, roll), i in owned:
        if i in done:
            continue
        shape, conf = gate.fit(gray, b, prior=0, roll=roll, upright=b) if prior == 0 else gate.fit(gray, b, prior=1)
        cx, cy = shape[:, 0].mean(), shape[:, 1].mean()
        eye = np.linalg.norm(shape[45] - shape[36])
        if conf >= gate.threshold and 0 <= cx < W and 0 <= cy < H and eye >= 10:
            gated.append((box68(shape), shape, conf))
            done.add(i)
    return gated


def gate_detections(gate, det, rgb, gray, dets, counts):
    """Ours through the SDM gate as web/src/pipeline.js detectAndAcquire tries them: every detection's
    acquire_starts_owned() or, when the best one's refinement is deferred (re-acquisition), its unrefined
    starts first and, when they fail, it refined (counts["refine_runs"]) with refined_starts_owned()."""
    H, W = rgb.shape[:2]
    if not (dets and dets[0].get("refinable") and dets[0]["score"] >= ACQUIRE_MIN_SCORE):
        return gate_starts(gate, gray, W, H, acquire_starts_owned(dets), prior=0)
    gated = gate_starts(gate, gray, W, H, acquire_starts_owned(dets[:1], sweeps=False), prior=0)
    if gated:   # the best one is acquired; the others' starts as a refinement would have left them
        rest = [(st, i) for st, i in refined_starts_owned(dict(dets[0], refined=True), dets[1:]) if i != 0]
    else:
        counts["refine_runs"] += 1
        rest = refined_starts_owned(det.refine(rgb, dets[0]), dets[1:])
    return gated + gate_starts(gate, gray, W, H, rest, prior=0)


def photo_gated(gate, det, rgb, gray, dets, counts, mirror=True):
    """Ours through the SDM gate as the pipeline's first frame after reset() (a photo; pipeline.js
    _firstAcquire) from the plain pass's detections `dets`: when that acquires nothing or only a fit under
    CONFIDENT_FIT, the zoomed-out pass too, the more confident kept; when neither acquires, (`mirror`) the
    mirrored frame. counts: zoom_pass / zoom_pass_found, mirror_pass / mirror_pass_found, refine_runs."""
    gated = gate_detections(gate, det, rgb, gray, dets, counts)
    sure = max((c for _, _, c in gated), default=-1.0)
    if sure >= CONFIDENT_FIT:
        return gated
    zoomed = gate_detections(gate, det, rgb, gray, det(rgb, zoom_out=ZOOM_OUT), counts)
    counts["zoom_pass"] += 1
    if zoomed and max(c for _, _, c in zoomed) > sure:
        gated = zoomed
        counts["zoom_pass_found"] += 1
    if not gated and mirror:
        gated = mirrored_second_chance(gate, det, rgb, gray, counts)
        counts["mirror_pass"] += 1
        counts["mirror_pass_found"] += bool(gated)
    return gated


def mirrored_second_chance(gate, det, rgb, gray, counts):
    """pipeline.js _mirroredAcquire, for a photo on which neither pass acquired anything: the plain pass,
    then the zoomed-out one, on the frame flipped left-right; the first fit there starts one more fit on
    the frame itself (mirrored_start). -> gate_starts()'s list (at most that one fit)."""
    H, W = rgb.shape[:2]
    m = np.ascontiguousarray(rgb[:, ::-1])
    mg = gate.native.rgb_to_gray(m)
    for zoom in (1, ZOOM_OUT):
        found = gate_detections(gate, det, m, mg, det(m, zoom_out=zoom), counts)
        if found:
            start = mirrored_start(found[0][1], W)
            return gate_starts(gate, gray, W, H, [(start, 0)], prior=0)
    return []


def tally_gated(a, gated, gts, pts):
    """Adds an image's gated fits to a set's counts: hits, false positives and, with hand labels `pts`,
    the NME of the fit kept for each face (what the pipeline gives; None: the face is missed)."""
    hit, fp, _ = score([g for g, _, _ in gated], gts)
    a["hit_gated"] += sum(hit)
    a["fp_gated"] += fp
    for g, gt_pts in zip(gts, pts or ()):
        kept = [sh for gb, sh, _ in gated if hits(gb, g)]
        a["nme_kept"].append(min(nme(sh, gt_pts) for sh in kept) if kept else None)


def nme(shape, gt):
    return float(np.linalg.norm(shape - gt, axis=1).mean() / np.linalg.norm(gt[36] - gt[45]))


class MediaPipe:
    def __init__(self):
        from teacher_labels import MP
        self.mp = MP()

    def __call__(self, rgb):
        return self.mp(np.ascontiguousarray(rgb))


def score(dets, gts):
    """-> (hit per gt [bool], fp count, matched det per gt)."""
    hit = [False] * len(gts)
    match = [None] * len(gts)
    fp = 0
    for d in dets:
        best = max(range(len(gts)), key=lambda g: iou(d, gts[g]), default=None)
        ok = [g for g in range(len(gts)) if hits(d, gts[g])]
        if ok:
            g = max(ok, key=lambda g: iou(d, gts[g]))
            if not hit[g]:
                hit[g], match[g] = True, d
        else:
            fp += 1
    return hit, fp, match


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default=ALL_SETS)
    ap.add_argument("--model", default=str(MODEL))
    ap.add_argument("--threshold", type=float, default=0.25)
    ap.add_argument("--no-haar", action="store_true")
    ap.add_argument("--no-mp", action="store_true")
    ap.add_argument("--limit", type=int, default=0, help="at most this many images per set (0: all)")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    import native
    det = OnnxDetector(args.model, args.threshold)
    gate = SdmGate()
    haar = None if args.no_haar else native.Detector((ROOT / "models" / "face_detector.bin").read_bytes())
    mp = None if args.no_mp else MediaPipe()
    names = args.sets.split(",")
    sets = build_sets(names)
    results = {"model": Path(args.model).name, "threshold": args.threshold, "sdm_acquire_threshold": gate.threshold,
               "criterion": "IoU>=0.3 or (centre inside, size ratio 0.5-2) against the 68-landmark box", "sets": {}}
    ms_ours = []
    for name in names:
        items = sets[name][:args.limit] if args.limit else sets[name]
        acc = {k: dict(hit=0, fp=0, fp_gated=0, hit_gated=0, ious=[], nme=[], zoom_pass=0, zoom_pass_found=0, refine_runs=0,
                       refined=0, nme_kept=[], mirror_pass=0, mirror_pass_found=0) for k in ("ours", "mediapipe", "haar")}
        acc["reacquire"] = dict(hit_gated=0, fp_gated=0, refine_runs=0, nme_kept=[])
        n_faces = sum(len(d["gts"]) for d in items)
        t_set = time.time()
        for k, d in enumerate(items):
            rgb, gts = d["rgb"], d["gts"]
            gray = native.rgb_to_gray(rgb)
            H, W = rgb.shape[:2]
            # ours
            t = time.perf_counter()
            ours = det(rgb)
            ms_ours.append((time.perf_counter() - t) * 1000) if (W, H) == (640, 480) else None
            methods = {"ours": [(o["box"], o["roll"], o["upright"]) for o in ours]}
            acc["ours"]["refined"] += bool(ours) and bool(ours[0].get("refined"))
            # the same frame re-acquired in a video (pipeline.js: one plain pass, the refinement deferred)
            tally_gated(acc["reacquire"], gate_detections(gate, det, rgb, gray, det(rgb, defer_refine=True), acc["reacquire"]),
                        gts, d["pts"] if name.startswith("lm_val") else None)
            if mp is not None:
                faces = d["mp"] if d.get("mp") is not None else mp(rgb)
                methods["mediapipe"] = [(box68(mp_to_68(f)), 0.0, None) for f in faces]
            if haar is not None:
                methods["haar"] = [(list(map(float, r[:4])), 0.0, None) for r in haar.detect(gray)]
            for meth, dl in methods.items():
                a = acc[meth]
                hit, fp, match = score([b for b, _, _ in dl], gts)
                a["hit"] += sum(hit)
                a["fp"] += fp
                a["ious"] += [iou(m, g) for m, g in zip(match, gts) if m is not None]
                if meth == "mediapipe":
                    continue   # MediaPipe's own landmarker decides; no SDM gate
                # SDM gate: ours as FaceTracker.acquire tries acquire_starts() (a detection is accepted when
                # one of its starts passes); Haar as process() fits each box with the detector prior
                # (both with FaceTracker::acquireFrom's refits)
                if meth == "ours":
                    gated = photo_gated(gate, det, rgb, gray, ours, a)
                else:
                    gated = gate_starts(gate, gray, W, H, [((b, 0.0), i) for i, (b, _, _) in enumerate(dl)], prior=1)
                tally_gated(a, gated, gts, d["pts"] if name.startswith("lm_val") else None)
                # NME of the fit from the detection matching each labelled face (hand labels only)
                if name.startswith("lm_val"):
                    for g, gt_pts in zip(gts, d["pts"]):
                        cand = [(b, r, u) for b, r, u in dl if hits(b, g)]
                        if cand:
                            b, r, u = max(cand, key=lambda br: iou(br[0], g))
                            shape, _ = gate.fit(gray, b, prior=0 if meth == "ours" else 1, roll=r, upright=u)
                            a["nme"].append(nme(shape, gt_pts))
            # MediaPipe NME (its mesh mapped to 68 points) where hand labels exist
            if mp is not None and name.startswith("lm_val"):
                faces = d["mp"] if d.get("mp") is not None else mp(rgb)
                for g, gt_pts in zip(gts, d["pts"]):
                    cand = [f for f in faces if hits(box68(mp_to_68(f)), g)]
                    if cand:
                        acc["mediapipe"]["nme"].append(nme(mp_to_68(cand[0]), gt_pts))
        row = {"images": len(items), "faces": n_faces}
        re = acc.pop("reacquire")
        kept = [v for v in re["nme_kept"] if v is not None]
        row["ours_reacquire"] = {"recall_sdm_gated": re["hit_gated"] / max(1, n_faces), "fp_per_image_sdm_gated": re["fp_gated"] / max(1, len(items)),
                                 "refine_runs_deferred": re["refine_runs"], "nme_kept": float(np.mean(kept)) if kept else None}
        for meth, a in acc.items():
            if meth == "mediapipe" and mp is None or meth == "haar" and haar is None:
                continue
            r = {"recall": a["hit"] / max(1, n_faces), "missed": n_faces - a["hit"], "fp_per_image": a["fp"] / max(1, len(items))}
            if a["ious"]:
                r["mean_iou"] = float(np.mean(a["ious"]))
            if meth != "mediapipe":
                r["recall_sdm_gated"] = a["hit_gated"] / max(1, n_faces)
                r["fp_per_image_sdm_gated"] = a["fp_gated"] / max(1, len(items))
            if meth == "ours":
                r["zoom_pass_images"], r["zoom_pass_acquired"] = a["zoom_pass"], a["zoom_pass_found"]
                r["refined_images"] = a["refined"]
                r["mirror_pass_images"], r["mirror_pass_acquired"] = a["mirror_pass"], a["mirror_pass_found"]
            if a["nme"]:
                r["nme_fit_from_box"] = float(np.mean(a["nme"])) if meth != "mediapipe" else None
                r["nme_median"] = float(np.median(a["nme"]))
                if meth == "mediapipe":
                    r["nme_mesh_mapped_to_68"] = float(np.mean(a["nme"]))
                r["nme_faces"] = len(a["nme"])
            if a["nme_kept"]:
                kept = [v for v in a["nme_kept"] if v is not None]
                r["nme_kept"] = float(np.mean(kept)) if kept else None
                r["nme_kept_miss_as_10pct"] = float(np.mean([0.10 if v is None else v for v in a["nme_kept"]]))
            row[meth] = r
        results["sets"][name] = row
        print(f"{name} ({len(items)} images, {n_faces} faces, {time.time()-t_set:.0f}s): " + "; ".join(
            f"{m} recall {row[m]['recall']:.3f} fp {row[m]['fp_per_image']:.3f}" +
            (f" gated {row[m]['recall_sdm_gated']:.3f}/{row[m]['fp_per_image_sdm_gated']:.3f}" if 'recall_sdm_gated' in row[m] else "") +
            (f" nme {row[m].get('nme_fit_from_box') or row[m].get('nme_mesh_mapped_to_68'):.4f}" if row[m].get('nme_faces') else "")
            for m in ("ours", "mediapipe", "haar") if m in row)
            + f"; ours re-acquired gated {row['ours_reacquire']['recall_sdm_gated']:.3f}/{row['ours_reacquire']['fp_per_image_sdm_gated']:.3f}"
            f" ({row['ours_reacquire']['refine_runs_deferred']} refinements)", flush=True)
    if ms_ours:
        results["python_ort_ms_640x480"] = {"median": float(np.median(ms_ours)), "frames": len(ms_ours),
                                           "note": "onnxruntime (Python, 1 thread) incl. resize+decode; the browser figure is in the model card"}
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
