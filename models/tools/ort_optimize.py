#!/usr/bin/env python3
"""Bakes onnxruntime's graph optimisations into a shipped ONNX model, so the runtime need not.

onnxruntime-web spends more of its cold start optimising a graph (level 'all') than running it:
measured in fresh Node processes on this project's machine, loading both shipped models took
about 1,200 ms optimised at load and 850 ms pre-optimised, and a frame runs at the same speed
(the int8 AU model's QDQ pairs become QLinearConv/QGemm either way; outputs bit-identical). So
the shipped files hold the graph onnxruntime's 'extended' level makes (the fusions are the CPU
execution provider's, which onnxruntime-web's wasm backend is; the 'layout' level's NCHWc
transforms are x86-only and are left out), marked with METADATA_KEY; the runtime opens a marked
file with graph optimisation off (web/src/ortSession.js) and any other model as before.

The result depends on the onnxruntime version only (recorded in the mark; the shipped files
come from onnxruntime 1.32.0), and optimising an optimised file gives the same bytes.

    python3 models/tools/ort_optimize.py models/au24.int8.onnx models/face_detector.onnx   # in place
"""
import argparse
import os
import tempfile
from pathlib import Path

import onnx
import onnxruntime as ort

# Also in web/src/ortSession.js: the file's own word that its graph is optimised.
METADATA_KEY = "aumotion.ort_optimized"


def optimize(src, dst=None):
    """Writes src's graph as onnxruntime's extended level leaves it, marked, to dst (default: src)."""
    src, dst = Path(src), Path(dst or src)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "optimized.onnx"
        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED
        opts.optimized_model_filepath = str(out)
        ort.InferenceSession(str(src), opts, providers=["CPUExecutionProvider"])
        model = onnx.load(str(out))
    kept = [p for p in model.metadata_props if p.key != METADATA_KEY]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    model.metadata_props.add(key=METADATA_KEY, value=f"extended, onnxruntime {ort.__version__}")
    tmp_dst = dst.with_name(dst.name + ".tmp")
    onnx.save(model, str(tmp_dst))
    os.replace(tmp_dst, dst)  # a failure above leaves the original file whole
    return dst


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="+", help="ONNX files, optimised in place")
    for path in ap.parse_args().models:
        print(f"optimised {optimize(path)}")


if __name__ == "__main__":
    main()
