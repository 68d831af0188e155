"""Empirical check of the teacher's Left/Right convention and of its pose convention.

On the liveportrait_driving clips (deliberate winks, head turns), every frame goes through our
tracker and the MediaPipe teacher (VIDEO mode). Our eye aspect ratios (EAR) are computed from the
iBUG landmarks: points 36-41 = the SUBJECT's right eye (the image's left side in a non-mirrored
video), 42-47 = the subject's left eye. If MediaPipe's eyeBlinkLeft is the subject's left eye, its
asymmetry (eyeBlinkLeft - eyeBlinkRight) correlates POSITIVELY with (EAR_right - EAR_left) (the
subject's left eye closing lowers EAR_left). Our landmarks follow winks only weakly, so wink
frames are picked from the teacher's (image-positioned) mesh, checked against our EAR, and the
teacher's two blink scores are compared on them. (Visual check: liveportrait_driving--d1 frame 12
shows the eye on the image's LEFT closed, i.e. the subject's RIGHT eye.)

The same frames compare the teacher's yaw/pitch/roll (teacher.py) with our EPnP pose.

    python3 models/au/check_left_right.py [--out .cache/au/left_right.json]
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from aus import BS_INDEX  # noqa: E402
from media import iter_video_rgba  # noqa: E402
from teacher import Teacher  # noqa: E402
from tracker import Tracker  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
VIDEOS = ROOT.parent / "shared" / "data" / "videos"


def ear(lm, idx):
    p = lm[idx]
    v = np.linalg.norm(p[1] - p[5]) + np.linalg.norm(p[2] - p[4])
    return v / (2.0 * np.linalg.norm(p[0] - p[3]) + 1e-6)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / ".cache" / "au" / "left_right.json"))
    args = ap.parse_args()
    tracker = Tracker()
    rows = []
    for clip in sorted(VIDEOS.glob("liveportrait_driving--*.mp4")):
        teacher = Teacher(video=True)
        tracker.reset()
        for i, ts, rgba in iter_video_rgba(clip):
            r = tracker.process(rgba)
            t = teacher(rgba[..., :3], ts)
            if r is None or t is None:
                continue
            lm = r.landmarks
            rows.append(dict(clip=clip.stem, frame=i,
                             ear_r=ear(lm, [36, 37, 38, 39, 40, 41]), ear_l=ear(lm, [42, 43, 44, 45, 46, 47]),
                             bl=float(t.blendshapes[BS_INDEX["eyeBlinkLeft"]]),
                             br=float(t.blendshapes[BS_INDEX["eyeBlinkRight"]]),
                             # MediaPipe mesh: 33/133 (outer/inner corner), 159/145 (upper/lower lid)
                             # of the eye on the image's LEFT in a non-mirrored frame.
                             mp_open_imgleft=float(np.linalg.norm(t.landmarks[159] - t.landmarks[145]) /
                                                   np.linalg.norm(t.landmarks[33] - t.landmarks[133])),
                             mp_open_imgright=float(np.linalg.norm(t.landmarks[386] - t.landmarks[374]) /
                                                    np.linalg.norm(t.landmarks[263] - t.landmarks[362])),
                             ours_ypr=r.yaw_pitch_roll.tolist(), ours_pose_ok=r.pose_ok,
                             teacher_ypr=t.yaw_pitch_roll.tolist()))
        teacher.close()
    ear_r = np.array([r["ear_r"] for r in rows]); ear_l = np.array([r["ear_l"] for r in rows])
    bl = np.array([r["bl"] for r in rows]); br = np.array([r["br"] for r in rows])
    d_ear = ear_r - ear_l          # > 0 when the subject's LEFT eye is the more closed one
    d_bs = bl - br                 # > 0 when the teacher says its "Left" is the more closed one
    mp_l = np.array([r["mp_open_imgleft"] for r in rows]); mp_r = np.array([r["mp_open_imgright"] for r in rows])
    out = {
        "frames": len(rows),
        "clips": sorted({r["clip"] for r in rows}),
        "corr(EAR_subjR-EAR_subjL, blinkLeft-blinkRight)": float(np.corrcoef(d_ear, d_bs)[0, 1]),
        "mean(blinkLeft-blinkRight) over all frames (teacher bias)": float(d_bs.mean()),
    }
    # Wink frames. Our SDM landmarks follow a wink only weakly (the shape model keeps the eyes
    # nearly symmetric), so wink frames are picked from the teacher's mesh geometry, which is
    # image-positioned and independent of its blendshape names (mesh 159/145 over 33/133 = the
    # eye on the image's left; 386/374 over 263/362 = the image's right): one eye less than half
    # as open as the other, which is open (> 0.15). Our EAR must agree on which eye is closed.
    winks = {"subject_right_eye_closed": (mp_l < 0.5 * mp_r) & (mp_r > 0.15),
             "subject_left_eye_closed": (mp_r < 0.5 * mp_l) & (mp_l > 0.15)}
    for name, m in winks.items():
        out[name] = {
            "frames": int(m.sum()),
            "clips": sorted({rows[k]["clip"] for k in np.flatnonzero(m)}),
            "mean our EAR 36-41 (subject's right)": float(ear_r[m].mean()) if m.any() else None,
            "mean our EAR 42-47 (subject's left)": float(ear_l[m].mean()) if m.any() else None,
            "frac our EAR says this eye is the more closed": float(
                ((ear_r < ear_l) if "right" in name else (ear_l < ear_r))[m].mean()) if m.any() else None,
            "mean teacher eyeBlinkLeft": float(bl[m].mean()) if m.any() else None,
            "mean teacher eyeBlinkRight": float(br[m].mean()) if m.any() else None,
            "frac teacher eyeBlinkRight > eyeBlinkLeft": float((br > bl)[m].mean()) if m.any() else None,
        }
    out["corr(teacher mesh openness image-left eye, our EAR 36-41)"] = float(np.corrcoef(mp_l, ear_r)[0, 1])
    ok = np.array([r["ours_pose_ok"] for r in rows])
    oy = np.array([r["ours_ypr"] for r in rows])[ok]; ty = np.array([r["teacher_ypr"] for r in rows])[ok]
    pose = {}
    for k, name in enumerate(("yaw", "pitch", "roll")):
        a, b = oy[:, k], ty[:, k]
        slope = float(np.polyfit(a, b, 1)[0])
        pose[name] = {"corr": float(np.corrcoef(a, b)[0, 1]), "slope teacher~ours": slope,
                      "mean ours": float(a.mean()), "mean teacher": float(b.mean()),
                      "std ours": float(a.std()), "std teacher": float(b.std()),
                      "mean abs diff": float(np.abs(a - b).mean())}
    out["pose_vs_ours"] = pose
    a, b = out["subject_right_eye_closed"], out["subject_left_eye_closed"]
    swapped = (a["frames"] and a["mean teacher eyeBlinkLeft"] > a["mean teacher eyeBlinkRight"]) or \
              (b["frames"] and b["mean teacher eyeBlinkRight"] > b["mean teacher eyeBlinkLeft"])
    out["verdict"] = ("teacher Left = subject's left (ARKit), no swap" if not swapped else
                      "teacher Left = image left (mirrored), swap Left/Right when mapping")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    np.savez(Path(args.out).with_suffix(".rows.npz"), clip=np.array([r["clip"] for r in rows]),
             frame=np.array([r["frame"] for r in rows]), ear_r=ear_r, ear_l=ear_l, bl=bl, br=br,
             mp_open_imgleft=mp_l, mp_open_imgright=mp_r, ours_ypr=np.array([r["ours_ypr"] for r in rows]),
             ours_pose_ok=np.array([r["ours_pose_ok"] for r in rows]),
             teacher_ypr=np.array([r["teacher_ypr"] for r in rows]))
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
