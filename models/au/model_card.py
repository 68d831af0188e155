#!/usr/bin/env python3
"""Renders models/MODEL_CARD_au24.md from models/au24.metrics.json (numbers are never hand-typed),
and, where they exist, models/au24.eval.json (models/au/evaluate.py: synthetic ramps, expression-photo
AUROC, AU response on rendered avatars) and metrics' `label_sources` (AU -> what it was learned from).

    python3 models/au/model_card.py
    python3 models/au/model_card.py --eval /tmp/x.eval.json --out /tmp/card.md   # a candidate's card, elsewhere
"""
import argparse
import hashlib
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WEAK = ("cheekPuff", "eyeWideLeft", "eyeWideRight", "noseSneer", "jawForward", "jawLeft", "jawRight")


def learned_from(sources, name):
    return ", ".join(sources.get(name, ["teacher"]))


def per_au_table(per_au, sources=None):
    """The validation metrics per AU; with `label_sources` in the metrics, what each AU was learned from."""
    extra = " learned from |" if sources is not None else ""
    rows = ["| AU | teacher std | ours std | MAE | Pearson r |" + extra, "|---|---|---|---|---|" + ("---|" if extra else "")]
    for name, m in per_au.items():
        r = f"{m['pearson_r']:.3f}" if "pearson_r" in m else "— (teacher std ≤ 0.05)"
        cell = f" {learned_from(sources, name)} |" if extra else ""
        rows.append(f"| {name} | {m['teacher_std']:.3f} | {m['pred_std']:.3f} | {m['mae']:.3f} | {r} |{cell}")
    return "\n".join(rows)


def jitter_table(rows):
    out = ["| clip | frame pairs | ours Σ\\|Δ\\| | teacher Σ\\|Δ\\| | still pairs | ours (still) | teacher (still) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        f = lambda v: "—" if v is None else f"{v:.3f}"
        out.append(f"| {r['clip']} | {r['pairs']} | {r['ours_mean_abs_delta']:.3f} | {r['teacher_mean_abs_delta']:.3f} | {r['still_pairs']} | {f(r['ours_still'])} | {f(r['teacher_still'])} |")
    return "\n".join(out)


def beyond_teacher_note(name, m, sources, ramps):
    """An AU that has a label source besides the teacher: say which, and how it does on the ramps."""
    note = (f"- **{name}**: the teacher's std on validation is {m['teacher_std']:.4f}; it is learned from: "
            f"{learned_from(sources, name)}.")
    s = (ramps or {}).get("per_au", {}).get(name)
    if s and s.get("frames"):
        verdict = "meets" if s["pass"] else "misses"
        note += (f" On held-out synthetic ramps: r {ramp_r(s, 2)}, crosstalk {fmt(s['crosstalk'], 2)}"
                 f" ({s['crosstalk_au'] or '—'}): it {verdict} the bar.")
    return note


def weak_notes(per_au, sources=None, ramps=None):
    notes = []
    for name in WEAK:
        m = per_au[name]
        if any(src != "teacher" for src in (sources or {}).get(name, [])):
            notes.append(beyond_teacher_note(name, m, sources, ramps))
        elif m["teacher_std"] <= 0.01:
            notes.append(f"- **{name}**: the teacher never moves it (std {m['teacher_std']:.4f}), so there is nothing to "
                         f"distil. Our output is near-constant too (std {m['pred_std']:.4f}): it is **not learned**, and an avatar "
                         f"driven by it will not show it. A different label source is needed.")
        else:
            r = f", Pearson r {m['pearson_r']:.2f}" if "pearson_r" in m else ""
            notes.append(f"- **{name}**: the teacher moves it a little (std {m['teacher_std']:.3f}); ours std {m['pred_std']:.3f}, "
                         f"MAE {m['mae']:.3f}{r}. We follow the teacher here, including its weakness.")
    return "\n".join(notes)


def stability_section():
    path = ROOT / "models" / "au24.stability.json"
    if not path.exists():
        return ""
    st = json.loads(path.read_text())
    rows = ["| 1€ setting | loss vs teacher | Σ\\|Δ\\| per frame (teacher) | on still pairs (teacher) |", "|---|---|---|---|"]
    for r in st["results"]:
        o = r["overall"]
        name = "none (raw)" if r["smoothing"] == "none" else f"minCutoff {r['smoothing']['minCutoff']}, beta {r['smoothing']['beta']}"
        if r["smoothing"] == st["default"]:
            name += " **(default)**"
        rows.append(f"| {name} | {o['loss']:.3f} | {o['jitter']:.3f} ({o['teacherJitter']:.3f}) | {o['still']:.4f} ({o['teacherStill']:.4f}) |")
    d = next(r["overall"] for r in st["results"] if r["smoothing"] == st["default"])
    verdict = "at most" if d["still"] <= d["teacherStill"] else "above"
    return f"""### With the pipeline's 1€ filter (what users get)
`node models/au/eval_stability.js` runs the shipped JS pipeline on the validation clips: tracker, crop, int8
model, then the filter. It covers all ten clips, pooled. On still pairs the default setting's jitter is {verdict} the teacher's
({d['still']:.4f} vs {d['teacherStill']:.4f}), and its loss against the teacher is {d['loss']:.3f}. The setting was chosen
on these same clips, from the {len(st['results']) - 1} tried, so this is a tuned and not a held-out figure.

""" + "\n".join(rows)


def dead_use(weight):
    if not weight:
        return "its labels there are left out of the loss rather than taught."
    return (f"its labels there only pull weakly toward 0 (weight {weight} of a measured AU's): right for most real "
            "faces, and a check on false activation, while the synthetic faces teach the expression.")


def channel_text(m):
    """Output channels at the five resolutions, as train_au.py recorded them (--channels)."""
    c = m["channels"]
    return (f"{c[0]} channels at 48×48 px, {c[1]} at 24×24, {c[2]} at 12×12, {c[3]} at 6×6, {c[4]} at 3×3; "
            "choose them with `models/au/time_arch.py`")


def render_mix(m):
    """The synthetic set's expressions, from what train_au.py recorded (train_au.render_mix)."""
    sparse, dense = m.get("synthetic_sparse_renders"), m.get("synthetic_dense_renders")
    if sparse is None or dense is None:
        return "renders of neutral faces, one of our AUs, or a few at once (how many of each was not recorded)"
    text = f"{sparse:,} sparse renders (neutral, one of our AUs, or a few at once)"
    if dense:
        text += (f" and {dense:,} dense ones (each AU on independently with p = 0.3, ~5.6 at once, so each is set in"
                 " about a quarter of them and no two are tied as on real faces)")
    creases = m.get("synthetic_crease_renders")
    if creases:
        text += (f"; the last {creases:,} of the dense ones also fold the skin where real faces crease (lines across the nose"
                 " for noseSneer, between the brows for browDown, on the forehead for a brow raise, across the lips for a pucker,"
                 " down from the mouth corners for mouthFrown, crow's feet for the squints; a quarter of them none, the rest at a"
                 " random depth, half of those with faint lines at rest)")
    return text


def data_section(m, v):
    """Where the labels come from: the teacher alone, or the teacher and the synthetic faces."""
    teacher = f"""**Teacher: MediaPipe Face Landmarker** (`face_landmarker.task`, Apache-2.0). Its 52 ARKit blendshapes
are mapped to our 24: same name, and the mean of Left and Right for mouthUpperUp, mouthLowerDown, mouthFrown
and noseSneer. MediaPipe's Left is the subject's left; this was checked on wink clips (`models/au/DATASET.md`).
The images are 300-W (landmarks/train, val), UTKFace, a set of facial-expression photos, and 38 face videos.
Together that is {m['train_samples']:,} training crops, and validation on other identities: {v['count']:,} crops.
Whole clips and photo sets go to one side or the other (`models/au/splits.py`)."""
    terms = """**Terms: 300-W is research use only, UTKFace is non-commercial research, and the expression photos and
videos are research and testing only. This model is therefore for research use only, not commercial use.**"""
    sources = m.get("label_sources")
    if not sources:
        return teacher + "\n\n" + terms
    synth_only = [n for n, s in sources.items() if "teacher" not in s]
    return f"""Two label sources, each supervising the AUs it measures (`models/au/train_au.py`):

{teacher} The teacher supervises every AU except {", ".join(synth_only)}: on those it outputs ~0
whatever the face does (see below), so {dead_use(m.get("dead_weight", 0))}

**Synthetic faces with exact labels** (`models/au/synth/`, the project's own renders): the MakeHuman head of
the PyPI package `anny` 0.6.2 (the default avatar's build: mesh, eyes, teeth, tongue, lashes, texture) with its
Face Units ARKit targets set to known weights, and an identity drawn per render from MakeHuman's age, gender and
ethnicity targets and about 280 local head, nose, mouth, chin, cheek, brow, eye and ear modifiers; skin tone,
blotches and brows, short hair, gaze, light (hemisphere, key, fill; colour, direction, tone mapping), head pose
(yaw σ 15°, pitch σ 9°, roll σ 7°), camera (fov 25–65°, face 28–80 % of the frame height), backgrounds (plain,
gradients, clutter, noise), blur, gain, contrast, noise, grey and JPEG quality 0.35–0.95, rendered by three.js in
headless Chromium. Expressions: {render_mix(m)}, plus ARKit shapes we do not output
(mouthFunnel, eyeSquint, cheekSquint, browInnerUp, ...) as distractors labelled 0. Every render goes through the
real tracker (detector, else the SDM from a landmark box on the drawn eyes, as a tracked frame starts) and the
runtime's crop: {m['synthetic_train_samples']:,} training crops; each batch is {round(100 * m['synth_fraction'])} % synthetic, its labels
weighted {m.get('synth_weight', 1):g}× (the net tells the two domains apart; a larger weight, with the dense renders' many labels,
cost teacher loss: `models/au/DATASET.md`).
Validation: 6 identities from a seed range never drawn for training, each AU ramped alone (below).
Terms: anny's code is Apache-2.0 and its MakeHuman mesh and Face Units targets are CC0 1.0; the renders and
the crops are the project's own.

{terms}"""


def fmt(v, digits=3):
    return "—" if v is None else f"{v:.{digits}f}"


def signed(v):
    return f"{round(v, 3) + 0.0:+.3f}"  # + 0.0: no "-0.000"


def ramp_r(s, digits=3):
    return "flat" if s["flat"] else fmt(s["r"], digits)


def skipped(section):
    """The eval section's skip reason as a card line, or None when it was measured."""
    return f"Not measured: {section['skipped']}." if "skipped" in section else None


def ramps_section(sec):
    if skipped(sec):
        return skipped(sec)
    bar = sec["bar"]
    rows = [f"Held-out synthetic identities ({sec['identities']}, {sec['frames']:,} frames; `{sec['source']}`), one AU "
            "ramped 0 → 1 → 0 with every other AU at 0. r: Pearson between the set weight and the AU's output "
            "(identities pooled; flat: the output's std < 0.005); out@1 / out@0: mean output at weight 1 and 0; crosstalk: "
            f"the largest rise (out@1 − out@0) of any other AU. Bar: r ≥ {bar['r_min']} and crosstalk ≤ "
            f"{bar['crosstalk_max']}. **{sec['passed']} of 24 pass.**", "",
            "| AU | r | r, median per identity | out@1 | out@0 | crosstalk (AU) | pass |", "|---|---|---|---|---|---|---|"]
    for name, s in sec["per_au"].items():
        if not s["frames"]:
            rows.append(f"| {name} | — | — | — | — | — | no ({s['why']}) |")
            continue
        rows.append(f"| {name} | {ramp_r(s)} | {fmt(s['r_identity_median'])} | {fmt(s['out_at_1'])} | {fmt(s['out_at_0'])} | "
                    f"{fmt(s['crosstalk'])} ({s['crosstalk_au'] or '—'}) | {'yes' if s['pass'] else '**no**'} |")
    return "\n".join(rows)


def auroc_cell(d):
    return f"{fmt(d['auroc'])} ({signed(d['mean_rise'])})"


def auroc_section(sec):
    if skipped(sec):
        return skipped(sec)
    rows = ["Each AU's output on the photos of an expression against the neutral photos (`faces/expressions`): AUROC, "
            "and in brackets the mean rise over neutral. MediaPipe = the teacher's labels on the same photos. "
            "\"val\" = identity groups held out of training; \"all\" includes the training photos, which the model was "
            "fitted to (against the teacher). Interval: paired bootstrap of ours − MediaPipe. The interval covers the "
            "photos, not the training run: retrained with another seed, the same recipe's noseSneer/disgust AUROC has "
            "ranged 0.52–0.73 (models/au/DATASET.md, \"Seed noise\"), so one model's place against MediaPipe on it "
            "is not a property of the recipe.", "",
            "| AU | vs neutral | photos | n (expression / neutral) | ours | MediaPipe | ours − MediaPipe, 95% |",
            "|---|---|---|---|---|---|---|"]
    for t in sec["tests"]:
        for split in ("val", "all"):
            d = t[split]
            ci = d["ours_minus_mediapipe_ci95"]
            ci = f"{ci[0]:+.2f} … {ci[1]:+.2f}" if ci else "—"
            rows.append(f"| {t['au']} | {t['emotion']} | {split} | {d['n_emotion']} / {d['n_neutral']} | {auroc_cell(d['ours'])} | "
                        f"{auroc_cell(d['mediapipe'])} | {ci} |")
    return "\n".join(rows)


def response_cells(d):
    if not d:
        return "— | — | — | —"
    return f"{d['verdict']} | {fmt(d['r'], 2)} | {fmt(d['response'], 2)} | {fmt(d['crosstalk'], 2)} ({d['crosstalk_au'] or '—'})"


def au_response_section(sec):
    if skipped(sec):
        return skipped(sec)
    yes_rule = (sec.get("criteria") or {}).get("yes", "r ≥ 0.5 and response ≥ 0.10")
    out = [f"`../shared/tools/au_response/run.sh` (rendered ARKit avatars, untextured, each AU ramped alone; `{sec['source']}`). "
           f"Verdict yes = {yes_rule}. This measures whether an AU responds on a rendered head, not accuracy on people."]
    for avatar, a in sec["avatars"].items():
        counts = ", ".join(f"{s} {n}" for s, n in a["yes"].items())
        out += ["", f"Avatar `{avatar}`: AUs that respond (yes of 24): {counts}.", "",
                "| AU | ours | r | response | crosstalk (AU) | MediaPipe | r | response | crosstalk (AU) |",
                "|---|---|---|---|---|---|---|---|---|"]
        for name, e in a["per_au"].items():
            out.append(f"| {name} | {response_cells(e.get('ours'))} | {response_cells(e.get('mediapipe'))} |")
    return "\n".join(out)


def no_regression_line(sec):
    if skipped(sec):
        return skipped(sec)
    return (f"Against the teacher on the validation split ({sec['count']:,} crops), the same definition as above: "
            f"loss {sec['loss_sum_sq']:.4f} over the 24 AUs, {sec['loss_sum_sq_moved']:.4f} over the "
            f"{len(sec['moved_aus'])} AUs the teacher moves (std > 0.05).")


def link(path):
    """A repository path as seen from models/ (where the card is)."""
    return path if Path(path).is_absolute() else f"../{path}"


def clip_curves_line(sec):
    if skipped(sec):
        return skipped(sec)
    return (f"Curves on the liveportrait driving clips (deliberate expressions), ours against MediaPipe for "
            f"{', '.join(sec['aus'])}: [`{sec['plot']}`]({link(sec['plot'])}) shows {', '.join(sec['plotted_clips'])}; "
            "per-clip maxima and 95th percentiles are in the eval JSON.")


def eval_sections(ev, source):
    """The card's sections from models/au24.eval.json (`source`); nothing at all while it is absent."""
    if ev is None:
        return ""
    m = ev["model"]
    return f"""## Per AU, measured one at a time and on expressions
_Generated from `{source}`: `{ev['generated_by']}` on {ev['date']}, model `{m['path']}` (sha256 {m['sha256'][:12]}…)._

{no_regression_line(ev['teacher_validation'])}

### Synthetic one-AU ramps
{ramps_section(ev['synthetic_ramps'])}

### Expression photos: AUROC against neutral
{auroc_section(ev['expression_auroc'])}

### AU response on rendered avatars
{au_response_section(ev['au_response'])}

### Real clips
{clip_curves_line(ev['clip_curves'])}

"""


def resaved_note(ev):
    """Names the evaluated file's hash beside the shipped one's when the optimisation step came after
    the evaluation (it changes the bytes, not the outputs)."""
    if ev is None:
        return ""
    shipped = ROOT / ev["model"]["path"]
    if not shipped.exists():
        return ""
    sha = hashlib.sha256(shipped.read_bytes()).hexdigest()
    if sha == ev["model"]["sha256"]:
        return ""
    return (f" The evaluation above ran on the file before that step (sha256 {ev['model']['sha256'][:12]}…); "
            f"the shipped file is sha256 {sha[:12]}….")


EVAL_STEP = "python3 models/au/evaluate.py --au-response DIR   # per-AU tables; DIR from ../shared/tools/au_response/run.sh --out DIR\n"


def repo_path(path):
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def load_eval(path):
    return json.loads(Path(path).read_text()) if Path(path).exists() else None


def np_mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--metrics", default=str(ROOT / "models" / "au24.metrics.json"))
    ap.add_argument("--eval", default=str(ROOT / "models" / "au24.eval.json"), help="models/au/evaluate.py's output (optional)")
    ap.add_argument("--out", default=str(ROOT / "models" / "MODEL_CARD_au24.md"))
    args = ap.parse_args()
    m = json.loads(Path(args.metrics).read_text())
    ev = load_eval(args.eval)
    sources = m.get("label_sources")
    ramps = ev["synthetic_ramps"] if ev else None
    v = m["validation"]
    src = "\n".join(f"| {k} | {s['count']} | {s['loss_sum_sq']:.3f} | {s['baseline']:.3f} |" for k, s in m["validation_by_source"].items())
    card = f"""# Model card: `au24.onnx` — 24 facial action units from an aligned face crop

_Generated by `python3 models/au/model_card.py` from `models/au24.metrics.json`._

## What it is
A compact CNN: 8 plain 3×3 convolutions with batch norm and ReLU ({channel_text(m)}), then a linear
layer over the 3×3×{m['channels'][-1]} map and a sigmoid. It has {m['parameters']:,} parameters and the file is {m['onnx_bytes'] / 1e6:.2f} MB (ONNX opset 17). Its input is
the RGB crop of {m['input'][1]}×{m['input'][2]} px that the C++ core makes from our SDM landmarks: a similarity transform
of the rigid points (eye corners, nose) onto a fixed template, in `wasm/src/face_crop.cpp`. Pixels are scaled
to 0..1, CHW. The output is 24 AU intensities, 0..1, in the order of `web/src/auNames.js`; Left/Right are the
subject's own side. It runs in onnxruntime-web (wasm backend) in the browser and in Node.

## Data and terms
{data_section(m, v)}

## Metrics (validation: held-out people and clips)
The paper's loss is the mean over frames of Σ over the 24 AUs of (ŷ − y)², against the teacher.

- **Ours: {v['loss_sum_sq']:.3f}** (the paper's VGG-Face on FEAFA: 0.268; the bar is ≤ 0.268)
- Baseline that always outputs the training mean: {v['baseline_train_mean_loss']:.3f}

| validation source | crops | loss | mean baseline |
|---|---|---|---|
{src}

Per AU:

{per_au_table(v['per_au'], sources)}

### AUs the teacher is known to be weak on
{weak_notes(v['per_au'], sources, ramps)}

### Stability (validation clips)
The table gives the mean over consecutive frames of Σ over AUs of |Δ|, for our output and for the teacher's.
"Still" pairs are those where the teacher itself changes by less than 0.05 in total. That selection favours
the teacher, since it picks exactly the frames where the teacher is still. Over whole clips, our change per frame
is at most the teacher's on {sum(r['ours_mean_abs_delta'] <= r['teacher_mean_abs_delta'] for r in m['jitter_sum_abs_delta_per_frame'])} of {len(m['jitter_sum_abs_delta_per_frame'])} clips.
On the teacher-still pairs the raw model output is higher (mean {np_mean([r['ours_still'] for r in m['jitter_sum_abs_delta_per_frame'] if r['ours_still'] is not None]):.3f} against {np_mean([r['teacher_still'] for r in m['jitter_sum_abs_delta_per_frame'] if r['teacher_still'] is not None]):.3f}).
The pipeline therefore smooths the AUs with a 1€ filter; see "With the pipeline's 1€ filter" below.

Raw model output, per clip (Python, float model, crops from the dataset):

{jitter_table(m['jitter_sum_abs_delta_per_frame'])}

{stability_section()}

{eval_sections(ev, repo_path(args.eval))}## Int8 (the shipped default)
`models/au24.int8.onnx` is `python3 models/au/quantize.py`: static QDQ quantisation with per-channel
int8 weights and uint8 activations, calibrated on 200 training crops (150 real, 50 synthetic). The runtime loads it by default.
Its last step bakes onnxruntime's graph optimisations into the file (`models/tools/ort_optimize.py`), so
onnxruntime-web opens it without optimising it again (a faster cold start) and gets the same outputs
(`tests/ort-session.test.js`).{resaved_note(ev)}

- Validation loss: {m['int8']['int8_loss']:.4f}, against {m['int8']['float32_loss']:.4f} for float32
- Size: {m['int8']['int8_bytes'] / 1e6:.2f} MB, against {m['int8']['float32_bytes'] / 1e6:.2f} MB

The float model stays in `models/au24.onnx`. Tests check that it matches PyTorch to 1e-4, and that
int8 stays close to it on a real crop.

## Speed
See `docs/BENCHMARKS.md` (`npm run bench`). It covers onnxruntime-web wasm in Node with one thread,
and in headless Chromium with 1 and 2 threads, for int8 and float32.

## Retrain
```sh
bash wasm/build-native.sh                  # the native core: crops are made by the runtime's code
python3 models/au/build_dataset.py         # teacher labels + our crops -> .cache/au (~7 min, 2 cores; tracks with the pinned SDM, below)
python3 models/au/splits.py                # identity-disjoint split
bash models/au/synth/build.sh              # synthetic faces with exact labels -> .cache/au/synth (~55 min)
python3 models/au/train_au.py              # -> models/au24.onnx, metrics, test vectors ({m['epochs']} epochs)
python3 models/au/quantize.py              # -> models/au24.int8.onnx (the runtime default)
python3 models/au/export_val_labels.py && node models/au/eval_stability.js   # 1€ filter stability
{EVAL_STEP if ev else ""}python3 models/au/model_card.py            # this card
```
Needs `../shared/data` (faces, landmarks, videos, teacher), PyPI `mediapipe`, `torch`, `onnx`, `onnxruntime`,
and for the synthetic faces Chromium (`apt-get install chromium`) and `node_modules`.
Training took {m['train_seconds']} s on 1 thread of a 2-core machine (another training on the other core).
The data set builders (build_dataset.py, synth/build_synth_dataset.py) track with the tracker of commit
`93d247e` (`models/au/tracker.py` DATASET_SDM_REVISION): its SDM model and its C++ core, taken from git history
and built into `.cache/au/` (needs g++): the shipped set was built with them, and the defaults rebuild it byte
for byte. Its landmarks are today's within 0.03 px (today's core sums the SDM regression in integers); today's
confidence head (issue 13) keeps a few dozen other photos and renders (`--sdm models/sdm68.bin`, with today's
core), and a retrain of the previous model on that set measured teacher loss 0.149 against its 0.139 (training variance), so it was not
shipped.
"""
    Path(args.out).write_text(card)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
