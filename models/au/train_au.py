#!/usr/bin/env python3
"""Train the compact AU regressor (24 action units, 0..1) from two label sources.

    python3 models/au/build_dataset.py        # teacher labels + our crops -> .cache/au/
    bash models/au/synth/build.sh             # synthetic faces with exact labels -> .cache/au/synth/
    python3 models/au/train_au.py             # -> models/au24.onnx + models/au24.metrics.json

* The teacher (MediaPipe's blendshapes on real photos and clips) supervises the AUs it measures;
  on TEACHER_DEAD it outputs ~0 whatever the face does, so there its labels only pull weakly
  toward 0 (--dead-weight): at full weight a teacher 0 on a real nose wrinkle would teach the net
  that nose wrinkles are not noseSneer, without it the net fires on ordinary real faces.
* Synthetic faces (anny/MakeHuman heads rendered with known blendshape weights, models/au/synth/)
  supervise all 24 with exact, one-AU-at-a-time labels. Each batch mixes both (--synth-fraction).

The crops of both come from the C++ core's cropFace (the same function the browser runs), made
from our own SDM landmarks. The loss is the paper's joint Euclidean loss, sum over AUs of
(y_hat - y)^2, masked per source, with mild per-AU weights so rarely-moving AUs are not ignored.
"""
import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from aus import AU_NAMES, LEFT_RIGHT as FLIP_PERMUTATION  # noqa: E402
from dataset import load_dataset, load_synth  # noqa: E402

INPUT = 96
# AUs the teacher does not measure (its std on real data is ~0, or it misses the expression: see
# the model card); learned from the synthetic faces, the teacher's 0 only a weak negative.
TEACHER_DEAD = ("jawLeft", "jawRight", "jawForward", "mouthFrown", "cheekPuff", "noseSneer")
TEACHER_MASK = np.array([0.0 if n in TEACHER_DEAD else 1.0 for n in AU_NAMES], np.float32)


# Output channels of the five resolutions (48, 24, 12, 6 and 3 px). In onnxruntime-web (int8, 1 thread,
# models/au/time_arch.py) the run time follows the multiply-adds of the 24 x 24 px layers most; the
# narrower nets measured so far were faster and less accurate (models/au/DATASET.md).
CHANNELS = (16, 24, 48, 96, 128)


def conv_bn(cin, cout, stride):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class AuNet(nn.Module):
    """A small VGG-style net for 96x96 crops: 8 plain 3x3 convolutions, ~15 M multiply-adds.

    Plain convolutions rather than MobileNet's depthwise ones: measured on these CPUs, they train
    4x faster in PyTorch and run well in onnxruntime-web's SIMD kernels. The head keeps the 3x3
    spatial layout (no global pooling) because where a feature is (left eye, mouth corner) matters.
    """

    def __init__(self, width=1.0, channels=CHANNELS):
        super().__init__()
        c = [max(8, int(v * width)) for v in channels]
        self.features = nn.Sequential(
            conv_bn(3, c[0], 2),                          # 48
            conv_bn(c[0], c[1], 2), conv_bn(c[1], c[1], 1),  # 24
            conv_bn(c[1], c[2], 2), conv_bn(c[2], c[2], 1),  # 12
            conv_bn(c[2], c[3], 2), conv_bn(c[3], c[3], 1),  # 6
            conv_bn(c[3], c[4], 2))                        # 3
        self.head = nn.Sequential(nn.Flatten(), nn.Dropout(0.2), nn.Linear(c[4] * 9, 24))

    def logits(self, x):
        return self.head(self.features(x))

    def forward(self, x):
        return torch.sigmoid(self.logits(x))


class GradientReversal(torch.autograd.Function):
    """Identity forward; the gradient times -scale backward (Ganin & Lempitsky 2015)."""

    @staticmethod
    def forward(ctx, x, scale):
        ctx.scale = scale
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad):
        return -ctx.scale * grad, None


class DomainHead(nn.Module):
    """Training only (--domain-weight): tells a synthetic crop's features from a real one's through a
    gradient reversal, so the shared features stop carrying which domain a face comes from. Without it
    the net can meet both sources on the dead AUs by telling the domains apart: exact labels on the
    renders, the teacher's 0 on real faces (models/au/DATASET.md). Not exported."""

    def __init__(self, features):
        super().__init__()
        self.net = nn.Sequential(nn.Flatten(), nn.Linear(features, 64), nn.ReLU(inplace=True), nn.Linear(64, 1))

    def forward(self, feats, scale):
        return self.net(GradientReversal.apply(feats, scale))[:, 0]


def similarity(n, gen, degrees, scale, shift):
    """n random similarity transforms (affine_grid's 2x3 form): rotation within +-degrees/2, scale within
    1 +- scale/2, shift within +-shift/2 of the half-size."""
    ang = (torch.rand(n, generator=gen) - 0.5) * math.radians(degrees)
    sc = 1 + (torch.rand(n, generator=gen) - 0.5) * scale
    tx, ty = ((torch.rand(2, n, generator=gen) - 0.5) * shift)
    theta = torch.zeros(n, 2, 3)
    theta[:, 0, 0] = torch.cos(ang) * sc
    theta[:, 0, 1] = -torch.sin(ang) * sc
    theta[:, 1, 0] = torch.sin(ang) * sc
    theta[:, 1, 1] = torch.cos(ang) * sc
    theta[:, 0, 2], theta[:, 1, 2] = tx, ty
    return theta


def mirror(theta, y, gen):
    """Half the batch flipped horizontally (in place in theta), with the Left/Right AUs of y swapped."""
    flip = torch.rand(theta.shape[0], generator=gen) < 0.5
    theta[flip, 0, :] *= -1
    theta[flip, 0, 2] *= -1
    y = y.clone()
    y[flip] = y[flip][:, FLIP_PERMUTATION]
    return theta, y


def light_draws(n, gen):
    """One frame's light and colour: gain, per-channel tint, contrast, gamma (photometric's arguments)."""
    gain = 1 + (torch.rand(n, 1, 1, 1, generator=gen) - 0.5) * 0.6
    tint = 1 + (torch.rand(n, 3, 1, 1, generator=gen) - 0.5) * 0.2
    contrast = 1 + (torch.rand(n, 1, 1, 1, generator=gen) - 0.5) * 0.5
    gamma = 1 + (torch.rand(n, 1, 1, 1, generator=gen) - 0.5) * 0.5
    return gain, tint, contrast, gamma


def photometric(x, gain, tint, contrast, gamma):
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = ((x - mean) * contrast + mean) * gain * tint
    return x.clamp(1e-4, 1) ** gamma


def blur_noise(x, gen):
    """Blur (webcam focus, motion) on 30 % of the batch, then sensor noise."""
    n = x.shape[0]
    blur = torch.rand(n, generator=gen) < 0.3
    if blur.any():
        k = torch.tensor([1.0, 2.0, 1.0])
        k = (k[:, None] * k[None, :] / 16).expand(3, 1, 3, 3)
        x[blur] = F.conv2d(F.pad(x[blur], (1, 1, 1, 1), mode="replicate"), k, groups=3)
    return x + torch.randn(x.shape, generator=gen) * 0.02 * torch.rand(n, 1, 1, 1, generator=gen)


def augment(x, y, gen):
    """Run-time-like perturbations on a batch of 128 px crops (N,3,128,128 float 0..1) -> 96 px."""
    n = x.shape[0]
    # Landmark jitter: small similarity perturbations of the crop.
    theta, y = mirror(similarity(n, gen, 12, 0.16, 0.08), y, gen)
    grid = F.affine_grid(theta, (n, 3, INPUT, INPUT), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    # Light and colour: gain, contrast, gamma, per-channel tint, sometimes gray.
    x = photometric(x, *light_draws(n, gen))
    gray = torch.rand(n, generator=gen) < 0.1
    x[gray] = x[gray].mean(1, keepdim=True).expand(-1, 3, -1, -1)
    return blur_noise(x, gen).clamp(0, 1), y


def to_input(crops_u8):
    """N,128,128,3 uint8 -> N,3,96,96 float, the plain (un-augmented) resize used for evaluation."""
    x = torch.from_numpy(crops_u8).permute(0, 3, 1, 2).float() / 255
    return F.interpolate(x, size=(INPUT, INPUT), mode="bilinear", align_corners=False, antialias=True)


def evaluate(model, crops, batch=256):
    model.eval()
    preds = []
    with torch.no_grad():
        for i in range(0, len(crops), batch):
            preds.append(model(to_input(crops[i:i + batch])).numpy())
    return np.concatenate(preds)


def metrics(pred, y, train_mean):
    se = ((pred - y) ** 2).sum(1)
    base = ((train_mean[None] - y) ** 2).sum(1)
    per_au = {}
    for k, name in enumerate(AU_NAMES):
        std = float(y[:, k].std())
        entry = {"teacher_std": round(std, 4), "mae": round(float(np.abs(pred[:, k] - y[:, k]).mean()), 4),
                 "pred_std": round(float(pred[:, k].std()), 4)}
        if std > 0.05:
            entry["pearson_r"] = round(float(np.corrcoef(pred[:, k], y[:, k])[0, 1]), 4)
        per_au[name] = entry
    return {"loss_sum_sq": round(float(se.mean()), 4), "baseline_train_mean_loss": round(float(base.mean()), 4),
            "count": int(len(y)), "per_au": per_au}


def render_mix():
    """How the synthetic training set was rendered, for the model card: the renders made and the indices
    from which render_synth.js draws dense expressions and skin creases (its DENSE_FROM and WRINKLES_FROM,
    the one place each is set)."""
    log = ROOT / ".cache" / "au" / "synth" / "train" / "build_log.json"
    renders = json.loads(log.read_text())["renders"] if log.exists() else None
    source = (HERE / "synth" / "render_synth.js").read_text()
    bounds = [re.search(rf"export const {name} = (\d+);", source) for name in ("DENSE_FROM", "WRINKLES_FROM")]
    if renders is None or not all(bounds):
        return {}
    dense_from, creases_from = (int(b.group(1)) for b in bounds)
    return {"synthetic_renders": renders, "synthetic_sparse_renders": min(renders, dense_from),
            "synthetic_dense_renders": max(0, renders - dense_from),
            "synthetic_crease_renders": max(0, renders - creases_from)}


def export_onnx(model, path):
    model.eval()
    dummy = torch.zeros(1, 3, INPUT, INPUT)
    torch.onnx.export(model, dummy, str(path), input_names=["crop"], output_names=["aus"], opset_version=17,
                      dynamo=False)


def test_vectors(model, count=3):
    """Seeded pseudo-random inputs (an LCG that tests/au.test.js reproduces) and the outputs."""
    state = 12345
    vectors = []
    for _ in range(count):
        vals = np.empty(3 * INPUT * INPUT, np.float32)
        for i in range(vals.size):
            state = (state * 1103515245 + 12345) % 2 ** 31
            vals[i] = (state >> 16) / 32768.0
        with torch.no_grad():
            out = model(torch.from_numpy(vals).reshape(1, 3, INPUT, INPUT)).numpy()[0]
        vectors.append([round(float(v), 6) for v in out])
    return {"lcg": "state = (state*1103515245 + 12345) mod 2^31; value = (state >> 16) / 32768; seed 12345",
            "shape": [1, 3, INPUT, INPUT], "outputs": vectors}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--synth-fraction", type=float, default=0.5, help="share of each batch from the synthetic set")
    ap.add_argument("--synth-weight", type=float, default=1.0,
                    help="weight of a synthetic sample's AUs: the net tells the domains apart, and without it keeps the teacher's "
                         "habits. 1: a dense render sets ~5.6 AUs (a sparse one ~1), and at 2 the synthetic labels took so much "
                         "of the loss that the teacher loss rose from 0.139 to 0.175 (models/au/DATASET.md)")
    ap.add_argument("--dead-weight", type=float, default=0.2,
                    help="the teacher's ~0 on TEACHER_DEAD AUs counts this fraction of the AU's weight (0: left out)")
    ap.add_argument("--synth-positive-weight", type=float, default=1.0,
                    help="extra factor on a synthetic AU whose label is > 0: each AU is set in ~6 %% of the renders, "
                         "and plain squared error lets a net shrink rare, subtle shapes toward 0")
    ap.add_argument("--synth-loss", choices=("mse", "bce"), default="mse",
                    help="loss on the synthetic faces' exact labels. mse: the paper's. bce: cross-entropy on the logits, "
                         "whose gradient (p - y) does not vanish where the sigmoid saturates: under squared error a rare "
                         "AU the net holds at ~0.01 gets 1/50 of the pull on its positives, and stays dead")
    ap.add_argument("--domain-weight", type=float, default=0.0,
                    help="weight of the domain-adversarial loss (DomainHead; 0: none, as shipped), ramped in from 0 over the run")
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--width", type=float, default=1.0)
    ap.add_argument("--channels", default=",".join(map(str, CHANNELS)),
                    help="output channels at the five resolutions (48, 24, 12, 6, 3 px), before --width")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--out", default=str(ROOT / "models" / "au24.onnx"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1, as shipped: the same run gives the same weights)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    t0 = time.time()
    data = load_dataset()
    tr, va = data["train_idx"], data["val_idx"]
    if args.limit:
        tr = tr[: args.limit]
    crops, labels = data["crops"], data["labels"].astype(np.float32)
    ytr = labels[tr]
    train_mean = ytr.mean(0)
    std = ytr.std(0)
    weights = torch.from_numpy(np.clip(0.15 / np.maximum(std, 0.02), 1.0, 3.0)).float()
    print(f"train {len(tr)} / val {len(va)} samples; per-AU weights {np.round(weights.numpy(), 2).tolist()}", flush=True)

    synth, synth_val = load_synth("train"), load_synth("val")
    if synth is None:
        raise SystemExit("no synthetic set: run the models/au/synth/ scripts first (MODEL_CARD_au24.md, Retrain)")
    n_synth = int(round(args.batch * args.synth_fraction))
    n_real = args.batch - n_synth
    print(f"synthetic: {len(synth['labels'])} train, {0 if synth_val is None else len(synth_val['labels'])} val", flush=True)
    # On real faces the teacher's 0 for a dead AU is right for most (neutral, smiling) and wrong for
    # the few that make the expression: --dead-weight > 0 keeps a weak pull toward 0 there, against
    # false activations on real faces; 0 leaves those AUs to the synthetic faces alone.
    teacher_w = weights * torch.from_numpy(np.where(TEACHER_MASK > 0, 1.0, args.dead_weight).astype(np.float32))

    channels = tuple(int(v) for v in args.channels.split(","))
    if len(channels) != 5 or min(channels) < 1:
        raise SystemExit(f"--channels needs 5 positive counts, got {args.channels}")
    model = AuNet(args.width, channels)
    domain = DomainHead(model.head[-1].in_features) if args.domain_weight > 0 else None
    params = list(model.parameters()) + (list(domain.parameters()) if domain else [])
    opt = torch.optim.AdamW(params, lr=args.lr, weight_decay=1e-4)
    steps = args.epochs * math.ceil(len(tr) / n_real)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps, pct_start=0.15)
    vcrops, vlabels = crops[va], labels[va]
    for epoch in range(args.epochs):
        model.train()
        order = tr[torch.randperm(len(tr), generator=gen).numpy()]
        synth_order = torch.randint(len(synth["labels"]), (len(order) // n_real + 1, n_synth), generator=gen).numpy()
        total, domain_total, te = 0.0, 0.0, time.time()
        for b, i in enumerate(range(0, len(order), n_real)):
            idx = np.sort(order[i:i + n_real])
            sidx = np.sort(synth_order[b])
            x = torch.from_numpy(np.concatenate([crops[idx], synth["crops"][sidx]])).permute(0, 3, 1, 2).float() / 255
            y = torch.from_numpy(np.concatenate([labels[idx], synth["labels"][sidx]]))
            x, y = augment(x, y, gen)
            # after augment: a flip swaps the Left/Right labels, and the weights follow the labels
            ws = args.synth_weight * torch.where(y[len(idx):] > 0, args.synth_positive_weight, 1.0)
            feats = model.features(x)
            logits = model.head(feats)
            if args.synth_loss == "mse":
                w = torch.cat([teacher_w.expand(len(idx), -1), ws])
                loss = (((torch.sigmoid(logits) - y) ** 2) * w).sum(1).mean()
            else:
                n = len(idx)
                real = ((torch.sigmoid(logits[:n]) - y[:n]) ** 2) * teacher_w
                synthetic = F.binary_cross_entropy_with_logits(logits[n:], y[n:], reduction="none") * ws
                loss = torch.cat([real, synthetic]).sum(1).mean()
            if domain is not None:
                # the usual schedule: the reversal's scale grows from 0 as the AU heads form
                p = (epoch + b * n_real / len(order)) / args.epochs
                scale = args.domain_weight * (2 / (1 + math.exp(-10 * p)) - 1)
                is_synth = torch.cat([torch.zeros(len(idx)), torch.ones(len(sidx))])
                # the head learns at full rate, the features get -scale times its gradient
                dloss = F.binary_cross_entropy_with_logits(domain(feats, scale), is_synth)
                domain_total += float(dloss.detach()) * len(idx)
                loss = loss + dloss
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
        pred = evaluate(model, vcrops)
        m = metrics(pred, vlabels, train_mean)
        live = TEACHER_MASK > 0
        teacher_loss = float(((pred[:, live] - vlabels[:, live]) ** 2).sum(1).mean())
        synth_loss = synthetic_loss(model, synth_val)
        print(f"epoch {epoch}: train weighted loss {total / len(order):.4f}  val loss {m['loss_sum_sq']:.4f} "
              f"(teacher-measured AUs {teacher_loss:.4f}, baseline {m['baseline_train_mean_loss']:.4f})  "
              f"synthetic val {synth_loss:.4f}" + (f"  domain loss {domain_total / len(order):.3f} (chance 0.693)" if domain else "") +
              f"  {time.time() - te:.0f}s", flush=True)
    # the last epoch ships (one-cycle schedule): no choice made on the validation sets, whose
    # synthetic ramps are the model card's held-out one-AU test
    export_onnx(model, args.out)
    out = {"validation": m, "validation_by_source": by_source(model, data, va, train_mean),
           "label_sources": label_sources(args.dead_weight),
           "synthetic_train_samples": int(len(synth["labels"])), **render_mix(), "synth_fraction": args.synth_fraction,
           "dead_weight": args.dead_weight, "synth_weight": args.synth_weight, "domain_weight": args.domain_weight,
           "synth_positive_weight": args.synth_positive_weight, "synth_loss": args.synth_loss,
           "jitter_sum_abs_delta_per_frame": jitter(model, data, va),
           "input": [3, INPUT, INPUT], "channels": list(channels), "width": args.width, "epochs": args.epochs, "train_samples": int(len(tr)),
           "parameters": int(sum(p.numel() for p in model.parameters())),
           "onnx_bytes": Path(args.out).stat().st_size, "train_seconds": round(time.time() - t0)}
    Path(args.out).with_suffix(".metrics.json").write_text(json.dumps(out, indent=2) + "\n")
    Path(args.out).with_suffix(".testvectors.json").write_text(json.dumps(test_vectors(model)) + "\n")
    print(json.dumps({k: v for k, v in out.items() if k != "validation"}, indent=1))
    print("val loss", m["loss_sum_sq"])


def label_sources(dead_weight):
    """AU -> what supervised it (the model card's "learned from")."""
    dead = ["synthetic"] + ([f"teacher's ~0 as a weak negative (weight {dead_weight})"] if dead_weight else [])
    return {n: (dead if n in TEACHER_DEAD else ["teacher", "synthetic"]) for n in AU_NAMES}


def synthetic_loss(model, synth_val):
    """Mean over the synthetic validation frames of the summed squared error (exact labels)."""
    if synth_val is None:
        return 0.0
    pred = evaluate(model, synth_val["crops"])
    return float(((pred - synth_val["labels"]) ** 2).sum(1).mean())


def jitter(model, data, va):
    """Frame-to-frame AU change on validation clips: ours vs the teacher's, on all consecutive
    frames and on still stretches (where the teacher's own AUs change by < 0.05 in sum)."""
    clips = data["clip"][va]
    rows = []
    for clip in np.unique(clips[clips != ""]):
        idx = va[clips == clip]
        idx = idx[np.argsort(data["frame"][idx])]
        consecutive = np.diff(data["frame"][idx]) == 1
        if consecutive.sum() < 5:
            continue
        pred = evaluate(model, data["crops"][idx])
        y = data["labels"][idx]
        dp = np.abs(np.diff(pred, axis=0)).sum(1)[consecutive]
        dy = np.abs(np.diff(y, axis=0)).sum(1)[consecutive]
        still = dy < 0.05
        rows.append({"clip": str(clip), "pairs": int(consecutive.sum()), "ours_mean_abs_delta": round(float(dp.mean()), 4),
                     "teacher_mean_abs_delta": round(float(dy.mean()), 4), "still_pairs": int(still.sum()),
                     "ours_still": round(float(dp[still].mean()), 4) if still.any() else None,
                     "teacher_still": round(float(dy[still].mean()), 4) if still.any() else None})
    return rows


def by_source(model, data, va, train_mean):
    res = {}
    kinds = data["kind"][va]
    for kind in np.unique(kinds):
        idx = va[kinds == kind]
        pred = evaluate(model, data["crops"][idx])
        m = metrics(pred, data["labels"][idx].astype(np.float32), train_mean)
        res[str(kind)] = {"loss_sum_sq": m["loss_sum_sq"], "baseline": m["baseline_train_mean_loss"], "count": m["count"]}
    return res


if __name__ == "__main__":
    main()
