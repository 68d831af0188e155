#!/usr/bin/env python3
"""Run time of AU-net architectures in onnxruntime-web (int8 as quantize.py makes it, 1 thread), before
training any: random weights, exported and quantised like the shipped model, timed together by
models/au/time_onnx_web.mjs. Use it to choose --channels for train_au.py; the ratios are what
carry over (a trained model on real crops runs ~20 % slower than random weights on random input
in this runtime, the architecture's ratios hold).

    python3 models/au/time_arch.py                                  # the shipped channels and candidates
    python3 models/au/time_arch.py --channels 16,24,48,96,128 16,16,32,64,96
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from quantize import Calibration, quantize  # noqa: E402
from train_au import CHANNELS, INPUT, AuNet  # noqa: E402

CANDIDATES = ["16,24,48,96,128", "16,24,48,64,96", "16,16,32,64,96", "12,18,36,72,96", "16,16,32,64,128"]


def build(channels, folder):
    torch.manual_seed(0)
    model = AuNet(1.0, channels).eval()
    for m in model.modules():  # trained-like batch-norm statistics, not the identity
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_var.uniform_(0.5, 2.0)
            m.running_mean.uniform_(-0.2, 0.2)
    name = "_".join(map(str, channels))
    fp = folder / f"{name}.onnx"
    torch.onnx.export(model, torch.zeros(1, 3, INPUT, INPUT), str(fp), input_names=["crop"], output_names=["aus"],
                      opset_version=17, dynamo=False)
    q = folder / f"{name}.int8.onnx"
    crops = np.random.default_rng(0).integers(0, 256, (16, 128, 128, 3), np.uint8)  # dataset-sized crops
    quantize(fp, q, Calibration(crops))
    return q, sum(p.numel() for p in model.parameters())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--channels", nargs="+", default=CANDIDATES, help="comma-separated channel lists (5 each)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        built = [(c, *build(tuple(int(v) for v in c.split(",")), folder)) for c in args.channels]
        out = subprocess.run(["node", str(HERE / "time_onnx_web.mjs"), *[str(q) for _, q, _ in built]],
                             capture_output=True, text=True, check=True, cwd=HERE.parents[1]).stdout
        times = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    shipped = ",".join(map(str, CHANNELS))
    base = next((t["median_ms"] for (c, _, _), t in zip(built, times) if c == shipped), None)
    print("| channels | parameters | int8 median ms | p10 ms | vs shipped |")
    print("|---|---|---|---|---|")
    for (c, _, n), t in zip(built, times):
        rel = f"{t['median_ms'] / base:.2f}x" if base else "-"
        print(f"| {c}{' (shipped)' if c == shipped else ''} | {n:,} | {t['median_ms']:.3f} | {t['p10_ms']:.3f} | {rel} |")


if __name__ == "__main__":
    main()
