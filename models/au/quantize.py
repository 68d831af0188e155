#!/usr/bin/env python3
"""Int8 quantisation of au24.onnx (static, QDQ, per-channel weights, calibrated on 200 training
crops: 150 real, 50 synthetic, so the activation ranges cover the expressions only the synthetic
faces show; the first convolution stays float, see first_conv) -> models/au24.int8.onnx, the model the runtime loads by default. Records the accuracy cost
(validation loss of both) in models/au24.metrics.json; speed of both is in docs/BENCHMARKS.md.

    python3 models/au/quantize.py                       # models/au24.onnx -> models/au24.int8.onnx
    python3 models/au/quantize.py --model DIR/au24.onnx  # a candidate: DIR/au24.int8.onnx, DIR/au24.metrics.json
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from dataset import load_dataset, load_synth  # noqa: E402
from train_au import to_input  # noqa: E402
sys.path.insert(0, str(ROOT / "models" / "tools"))
from ort_optimize import optimize  # noqa: E402


class Calibration(CalibrationDataReader):
    def __init__(self, crops):
        self.batches = iter([{"crop": to_input(crops[i:i + 1]).numpy()} for i in range(len(crops))])

    def get_next(self):
        return next(self.batches, None)


def first_conv(path):
    """The name of the model's first Conv node. It stays float: with 3 input channels onnxruntime-web's
    int8 convolution is its slowest kernel here (0.38 ms of the 1.34 ms a frame; the float one 0.14 ms,
    measured with its profiler on one thread), and the image's own 8 bits gain nothing from int8."""
    return next(n.name for n in onnx.load(str(path)).graph.node if n.op_type == "Conv")


def quantize(src, dst, calibration):
    """The shipped int8 recipe (also models/au/time_arch.py's): static QDQ, uint8 activations, per-channel
    int8 weights, the first convolution kept float; saved with onnxruntime's graph optimisations baked
    in (models/tools/ort_optimize.py: a faster cold start, the same outputs)."""
    quantize_static(str(src), str(dst), calibration, quant_format=QuantFormat.QDQ,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8, per_channel=True,
                    nodes_to_exclude=[first_conv(src)])
    optimize(dst)


def loss(path, crops, labels):
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    preds = np.concatenate([sess.run(None, {"crop": to_input(crops[i:i + 1]).numpy()})[0] for i in range(len(crops))])
    return float(((preds - labels) ** 2).sum(1).mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=str(ROOT / "models" / "au24.onnx"),
                    help="float model; the int8 one and the metrics are written beside it")
    args = ap.parse_args()
    data = load_dataset()
    rng = np.random.default_rng(0)
    synth, synth_val = load_synth("train"), load_synth("val")
    calib = np.concatenate([data["crops"][rng.choice(data["train_idx"], 150, replace=False)],
                            synth["crops"][rng.choice(len(synth["crops"]), 50, replace=False)]])
    va = data["val_idx"]
    src = Path(args.model)
    dst = src.with_suffix(".int8.onnx")
    quantize(src, dst, Calibration(calib))
    crops, labels = data["crops"][va], data["labels"][va]
    result = {"float32_loss": loss(src, crops, labels), "int8_loss": loss(dst, crops, labels),
              "float32_bytes": src.stat().st_size, "int8_bytes": dst.stat().st_size}
    if synth_val is not None:
        result["float32_synthetic_val_loss"] = loss(src, synth_val["crops"], synth_val["labels"])
        result["int8_synthetic_val_loss"] = loss(dst, synth_val["crops"], synth_val["labels"])
    metrics_path = src.with_suffix(".metrics.json")
    metrics = json.loads(metrics_path.read_text())
    metrics["int8"] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in result.items()}
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
