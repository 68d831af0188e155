#!/usr/bin/env python3
"""Does a neutral reference help the AU net? (issue 12: the ramps fail on which look a held-out identity
gets, models/au/DATASET.md.) A probe, not the shipped recipe: the net sees the current crop and a neutral
crop of the same person (6 channels); with no neutral at hand the reference is the current crop itself
("self", what an uncalibrated user or a video would give).

    python3 models/au/neutral_reference_probe.py partners     # neutral partners of the kept synthetic train
                                                              # renders -> .cache/au/synth/train_neutral/ (~25 min
                                                              # for 6,941 on 2 cores; render_neutral_partners.mjs)
    python3 models/au/neutral_reference_probe.py train --out A.pt [--epochs 6] [--self-fraction 0.2]
    python3 models/au/neutral_reference_probe.py eval A.pt neutral|own|self --out A.json   # or: eval M.onnx onnx
    python3 models/au/neutral_reference_probe.py export A.pt --out A.onnx   # for time_onnx_web.mjs (input 1x6x96x96)

References. Synthetic: the render's neutral partner (same identity, look and light, pose and gaze drawn
again), except --self-fraction of them and the renders whose partner the tracker did not keep, which get
themselves. Real (within one split): an expression photo gets another neutral photo of its identity group,
a clip frame one of the clip's 5 frames with the least teacher expression; the others themselves.
Validation ramps ("neutral"): the same identity's and ramp's first frame at weight 0. Mode "own" takes the
clips' references without the teacher, as the runtime would have to: each clip frame gets the clip's frame
whose output, the crop given twice, shows the least expression; photos get themselves.

Training is train_au.py's recipe (squared error, per-AU weights, the teacher's dead AUs at --dead-weight
0.2, half of each batch synthetic at weight 1, one-cycle AdamW) with one augmentation for both crops (the
same flip and light; the reference with its own small extra jitter, gain, blur and noise); `eval` writes
evaluate.py's sections, the ramps after the runtime's calibration too (AuCalibration: the per-identity
median at rest as the baseline), and the expression AUROCs on the photos of groups that have a neutral.
"""
import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE / "synth"))
import evaluate as E  # noqa: E402
import splits  # noqa: E402
import train_au as T  # noqa: E402
from dataset import load_dataset, load_synth  # noqa: E402

SYNTH = ROOT / ".cache" / "au" / "synth"
PARTNERS = SYNTH / "train_neutral"
CALM_FRAMES = 5  # a clip frame's reference: one of the clip's frames with the least teacher expression


class PairNet(T.AuNet):
    """train_au.AuNet with a 6-channel first layer: the crop, then its reference."""

    def __init__(self, channels=T.CHANNELS):
        super().__init__(1.0, channels)
        self.features[0] = T.conv_bn(6, channels[0], 2)


# ---------------------------------------------------------------------------------------------
# partners


def partners():
    """Renders and tracks a neutral partner for every kept synthetic train render."""
    meta = np.load(SYNTH / "train" / "meta.npz")
    PARTNERS.mkdir(parents=True, exist_ok=True)
    rows = PARTNERS / "rows.json"
    rows.write_text(json.dumps(sorted(set(meta["sample"].tolist()))))
    subprocess.run(["node", str(HERE / "synth" / "render_neutral_partners.mjs"), str(SYNTH / "train"), str(PARTNERS), str(rows)],
                   check=True)
    from build_synth_dataset import track_renders
    from tracker import dataset_tracker
    samples = [json.loads(line) for line in (PARTNERS / "samples.jsonl").read_text().splitlines() if line]
    res = track_renders(PARTNERS, samples, *dataset_tracker(None))  # the tracker the synthetic set was built with
    kept = [k for k, r in enumerate(res) if not isinstance(r, str)]
    np.save(PARTNERS / "crops.npy", np.stack([res[k][0] for k in kept]))
    np.savez(PARTNERS / "meta.npz", sample_row=np.asarray([samples[k]["row"] for k in kept], np.int32),
             init=np.asarray([res[k][3] for k in kept], np.int8))
    print(f"{len(samples)} partners rendered, {len(kept)} tracked -> {PARTNERS}")


def partner_of(synth):
    """Synthetic train row -> row of the partner crops, -1 where there is none."""
    pm = np.load(PARTNERS / "meta.npz")
    row_of = {int(s): k for k, s in enumerate(synth["sample"])}
    out = np.full(len(synth["labels"]), -1)
    for k, s in enumerate(pm["sample_row"]):
        if int(s) in row_of:
            out[row_of[int(s)]] = k
    return out, np.load(PARTNERS / "crops.npy")


# ---------------------------------------------------------------------------------------------
# references of the real set


def real_references(meta, rows, rng):
    """rows (one split) -> each row's reference row in the same split; rng None: the first candidate."""
    src, group, emo, clip = meta["source"], meta["group"], meta["emotion"], meta["clip"]
    expression = meta["labels"][:, T.TEACHER_MASK > 0].sum(1)
    rows = np.asarray(rows)
    neutral, calm = {}, {}
    for i in rows:
        if src[i] == "expr" and emo[i] == "neutral":
            neutral.setdefault(group[i], []).append(i)
    for c in np.unique(clip[rows]):
        if c:
            idx = rows[clip[rows] == c]
            calm[c] = idx[np.argsort(expression[idx])[:CALM_FRAMES]]
    choose = (lambda cand: cand[rng.integers(len(cand))]) if rng is not None else (lambda cand: cand[0])
    ref = rows.copy()
    for k, i in enumerate(rows):
        if src[i] == "expr" and group[i] in neutral:
            cand = [j for j in neutral[group[i]] if j != i]
            if cand:
                ref[k] = choose(cand)
        elif clip[i]:
            ref[k] = choose(calm[clip[i]])
    return ref


# ---------------------------------------------------------------------------------------------
# augmentation


def compose(a, b):
    """The 2x3 transform a after b."""
    row = torch.tensor([0, 0, 1.0]).expand(len(a), 1, 3)
    return (torch.cat([a, row], 1) @ torch.cat([b, row], 1))[:, :2]


def augment_pair(x, r, self_ref, y, gen):
    """train_au.augment for a crop and its reference (N,3,128,128, 0..1) -> N,6,96,96: one flip and one light
    for both (the same session); the reference with its own small jitter, gain, blur and noise; where
    self_ref, the reference is the augmented crop itself, exactly what the runtime would pass."""
    n = x.shape[0]
    theta, y = T.mirror(T.similarity(n, gen, 12, 0.16, 0.08), y, gen)
    theta_ref = compose(theta, T.similarity(n, gen, 4, 0.05, 0.03))

    def warp(t, img):
        grid = F.affine_grid(t, (n, 3, T.INPUT, T.INPUT), align_corners=False)
        return F.grid_sample(img, grid, mode="bilinear", padding_mode="border", align_corners=False)

    xa, ra = warp(theta, x), warp(theta_ref, r)
    gain, tint, contrast, gamma = T.light_draws(n, gen)
    xa = T.photometric(xa, gain, tint, contrast, gamma)
    ra = T.photometric(ra, gain * (1 + (torch.rand(n, 1, 1, 1, generator=gen) - 0.5) * 0.1), tint, contrast, gamma)
    gray = torch.rand(n, generator=gen) < 0.1
    xa[gray] = xa[gray].mean(1, keepdim=True).expand(-1, 3, -1, -1)
    ra[gray] = ra[gray].mean(1, keepdim=True).expand(-1, 3, -1, -1)
    xa, ra = T.blur_noise(xa, gen).clamp(0, 1), T.blur_noise(ra, gen).clamp(0, 1)
    ra[self_ref] = xa[self_ref]
    return torch.cat([xa, ra], 1), y


def to_pair(crops_u8, refs_u8):
    return torch.cat([T.to_input(crops_u8), T.to_input(refs_u8)], 1)


# ---------------------------------------------------------------------------------------------
# train


def train(args):
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    data = load_dataset()
    meta = splits.load()["meta"]
    tr = data["train_idx"]
    crops, labels = data["crops"], data["labels"].astype(np.float32)
    weights = torch.from_numpy(np.clip(0.15 / np.maximum(labels[tr].std(0), 0.02), 1.0, 3.0)).float()
    teacher_w = weights * torch.from_numpy(np.where(T.TEACHER_MASK > 0, 1.0, args.dead_weight).astype(np.float32))
    synth = load_synth("train")
    partner, partner_crops = partner_of(synth)
    print(f"synthetic {len(partner)}, with a neutral partner {(partner >= 0).sum()}", flush=True)
    n_synth = n_real = args.batch // 2
    model = PairNet()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps = args.epochs * math.ceil(len(tr) / n_real)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps, pct_start=0.15)
    t0 = time.time()
    for epoch in range(args.epochs):
        model.train()
        order = tr[torch.randperm(len(tr), generator=gen).numpy()]
        synth_order = torch.randint(len(synth["labels"]), (len(order) // n_real + 1, n_synth), generator=gen).numpy()
        refmap = dict(zip(tr.tolist(), real_references(meta, tr, rng).tolist()))
        total, te = 0.0, time.time()
        for b, i in enumerate(range(0, len(order), n_real)):
            idx, sidx = np.sort(order[i:i + n_real]), np.sort(synth_order[b])
            ridx = np.array([refmap[j] for j in idx])
            sp = partner[sidx]
            use = (sp >= 0) & (rng.random(len(sidx)) >= args.self_fraction)
            sref = synth["crops"][sidx].copy()
            sref[use] = partner_crops[sp[use]]
            x = torch.from_numpy(np.concatenate([crops[idx], synth["crops"][sidx]])).permute(0, 3, 1, 2).float() / 255
            r = torch.from_numpy(np.concatenate([crops[ridx], sref])).permute(0, 3, 1, 2).float() / 255
            y = torch.from_numpy(np.concatenate([labels[idx], synth["labels"][sidx]]))
            x, y = augment_pair(x, r, torch.from_numpy(np.concatenate([ridx == idx, ~use])), y, gen)
            w = torch.cat([teacher_w.expand(len(idx), -1), torch.ones(len(sidx), y.shape[1])])
            loss = (((model(x) - y) ** 2) * w).sum(1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
        print(f"epoch {epoch}: train loss {total / len(order):.4f}  {time.time() - te:.0f}s", flush=True)
        torch.save(model.state_dict(), args.out)
    print(f"{args.out} in {time.time() - t0:.0f} s")


# ---------------------------------------------------------------------------------------------
# eval


class PairModel:
    """evaluate.Model's predict() for the pair net: each crop with its reference (mode neutral), itself (self), or
    on clips the clip's calmest frame by the net's own output (own; the ramps as in neutral, photos themselves)."""

    def __init__(self, path, mode):
        torch.set_num_threads(2)
        self.net = PairNet()
        self.net.load_state_dict(torch.load(path))
        self.net.eval()
        self.mode = mode
        self.ramps = np.load(SYNTH / "val" / "meta.npz")
        self.split = splits.load()
        self.meta = self.split["meta"]
        self._dataset_refs = None

    def ramp_refs(self):
        m = self.ramps
        ref = np.arange(len(m["frame"]))
        for k in range(len(ref)):
            rest = np.flatnonzero((m["identity"] == m["identity"][k]) & (m["ramp_au"] == m["ramp_au"][k]) & (m["ramp_weight"] == 0))
            if len(rest):
                ref[k] = rest[np.argmin(m["frame"][rest])]
        return ref

    def dataset_refs(self, crops):
        if self._dataset_refs is None:
            self._dataset_refs = np.arange(len(self.meta["source"]))
            for rows in (self.split["train"], self.split["val"]):
                self._dataset_refs[rows] = real_references(self.meta, rows, None) if self.mode == "neutral" else self.own_calm(crops, rows)
        return self._dataset_refs

    def own_calm(self, crops, rows):
        """Mode own: a clip frame's reference is the clip's frame whose own output (crop given twice) shows the
        least expression on the AUs the teacher moves, what the runtime could pick without the teacher; photos
        get themselves."""
        ref, clip = rows.copy(), self.meta["clip"]
        for c in np.unique(clip[rows]):
            if c:
                idx = rows[clip[rows] == c]
                calm = idx[np.argmin(self.run(crops, idx, idx)[:, T.TEACHER_MASK > 0].sum(1))]
                ref[clip[rows] == c] = calm
        return ref

    def run(self, crops, rows, refs, chunk=256):
        out = np.empty((len(rows), T.TEACHER_MASK.size), np.float32)
        with torch.no_grad():
            for i in range(0, len(rows), chunk):
                a, b = (np.ascontiguousarray(crops[k[i:i + chunk]]) for k in (rows, refs))
                out[i:i + chunk] = self.net(to_pair(a, b)).numpy()
        return out

    def predict(self, crops, rows=None):
        rows = np.arange(len(crops)) if rows is None else np.asarray(rows)
        if self.mode == "self":
            refs = rows
        else:  # the ramps or the real set, told apart by their length
            refs = (self.ramp_refs() if len(crops) == len(self.ramps["frame"]) else self.dataset_refs(crops))[rows]
        return self.run(crops, rows, refs)


def calibrated_ramps(model):
    """The ramp bar on the outputs after AuCalibration, its baseline each identity's median at rest."""
    meta = np.load(SYNTH / "val" / "meta.npz")
    pred = model.predict(np.load(SYNTH / "val" / "crops.npy", mmap_mode="r")).astype(np.float64)
    ident, w, ramp = meta["identity"], meta["ramp_weight"].astype(np.float64), meta["ramp_au"]
    for i in np.unique(ident):
        base = np.minimum(0.9, np.median(pred[(ident == i) & (w == 0)], 0))
        pred[ident == i] = np.clip((pred[ident == i] - base) / (1 - base), 0, 1)
    scores = [E.ramp_scores(w[ramp == k], pred[ramp == k], k, ident[ramp == k]) for k in range(len(E.AU_NAMES))]
    return {"passed": int(sum(E.meets_ramp_bar(s) for s in scores)), "mean_r": float(np.mean([s["r"] or 0 for s in scores])),
            "r": {n: s["r"] for n, s in zip(E.AU_NAMES, scores)}}


def expression_with_neutral(model):
    """evaluate.py's expression AUROCs on the photos of the identity groups that have a neutral photo."""
    data = E.load_au_dataset(E.CACHE)
    src, group, emo = (data["meta"][k] for k in ("source", "group", "emotion"))
    with_neutral = set(group[(src == "expr") & (emo == E.NEUTRAL)])
    rows = np.flatnonzero((src == "expr") & np.isin(group, list(with_neutral)))
    return E.expression_auroc(data, E.Predictions(model, data, rows), rows)


def evaluate(args):
    model = E.Model(Path(args.model)) if args.mode == "onnx" else PairModel(args.model, args.mode)
    out = {"generated_by": "python3 models/au/neutral_reference_probe.py" + "".join(f" {a}" for a in sys.argv[1:]),
           "model": E.describe_model(Path(args.model)), "mode": args.mode,
           "synthetic_ramps": E.synthetic_ramps(model, SYNTH / "val"), "calibrated_ramps": calibrated_ramps(model),
           **E.dataset_sections(model, E.CACHE, Path(args.out).with_suffix(".png")),
           "expression_with_neutral": expression_with_neutral(model), "au_response": E.au_response(None)}
    Path(args.out).write_text(json.dumps(E.rounded(out), indent=1, allow_nan=False) + "\n")
    print(E.summary(out))
    print(f"calibrated ramps: {out['calibrated_ramps']['passed']}/24, mean r {out['calibrated_ramps']['mean_r']:.3f}")


def export(args):
    net = PairNet()
    net.load_state_dict(torch.load(args.model))
    net.eval()
    torch.onnx.export(net, torch.zeros(1, 6, T.INPUT, T.INPUT), args.out, input_names=["crop"], output_names=["aus"],
                      opset_version=17, dynamo=False)
    print(f"wrote {args.out}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("partners")
    t = sub.add_parser("train")
    t.add_argument("--out", required=True)
    t.add_argument("--epochs", type=int, default=6)
    t.add_argument("--self-fraction", type=float, default=0.2, help="share of synthetic samples referenced to themselves")
    t.add_argument("--dead-weight", type=float, default=0.2)
    t.add_argument("--batch", type=int, default=128)
    t.add_argument("--lr", type=float, default=3e-3)
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--threads", type=int, default=1)
    e = sub.add_parser("eval")
    e.add_argument("model")
    e.add_argument("mode", choices=("neutral", "own", "self", "onnx"))
    e.add_argument("--out", required=True)
    x = sub.add_parser("export")
    x.add_argument("model")
    x.add_argument("--out", required=True)
    args = ap.parse_args()
    {"partners": lambda a: partners(), "train": train, "eval": evaluate, "export": export}[args.cmd](args)


if __name__ == "__main__":
    main()
