#!/usr/bin/env python3
"""Converts an OpenCV new-style Haar cascade XML into the compact `face_detector.bin` that
wasm/src/face_detector.cpp loads.

Usage: python3 models/tools/convert_haar.py [cascade.xml] [out.bin]
       (defaults: models/third_party/haarcascade_frontalface_default.xml -> models/face_detector.bin)

Binary layout, little-endian, no padding (every block stays 4-byte aligned):

    char[4]  magic "AUHC"
    u32      version (1)
    u32      window width, window height           (24, 24)
    u32      nStages, nClassifiers, nRects
    u32      stageCount[nStages]                   weak classifiers per stage, in order
    f32      stageThreshold[nStages]               as in the XML (the loader subtracts OpenCV's 1e-5)
    u32      rectCount[nClassifiers]               rectangles of each classifier's feature (1..3)
    f32      nodeThreshold[nClassifiers]           stump threshold on the normalised feature value
    f32      leftLeaf[nClassifiers]                added to the stage sum when value <  threshold
    f32      rightLeaf[nClassifiers]               added to the stage sum when value >= threshold
    u8       rect[nRects][4]                       x, y, w, h inside the window
    f32      rectWeight[nRects]
    u32      crc32 (zlib.crc32) of every byte before it

Each classifier's feature rectangles are stored inline, in classifier order, so the runtime never
needs the XML's feature index table. The conversion keeps OpenCV's values bit-for-bit: OpenCV also
reads every threshold, leaf and weight as float32.
"""
import struct
import sys
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_XML = ROOT / "models" / "third_party" / "haarcascade_frontalface_default.xml"
DEFAULT_OUT = ROOT / "models" / "face_detector.bin"
MAGIC = b"AUHC"
VERSION = 1


def _numbers(node, cast):
    return [cast(t) for t in node.text.split()]


def parse_cascade(xml_path):
    """Returns dict(window, stages=[(threshold, [(featureIdx, thr, left, right)])], features=[rects])."""
    root = ET.parse(xml_path).getroot()
    cascade = root.find("cascade")
    assert cascade is not None, "not a new-style OpenCV cascade (no <cascade> node)"
    assert cascade.findtext("stageType").strip() == "BOOST"
    assert cascade.findtext("featureType").strip() == "HAAR"
    window = (int(cascade.findtext("width")), int(cascade.findtext("height")))
    max_cat = cascade.find("featureParams").findtext("maxCatCount")
    assert int(max_cat or 0) == 0, "categorical (LBP-style) nodes are not supported"

    stages = []
    for stage in cascade.find("stages"):
        weak = []
        for wc in stage.find("weakClassifiers"):
            nodes = wc.findtext("internalNodes").split()
            leaves = _numbers(wc.find("leafValues"), float)
            # A stump is one node "left right featureIdx threshold" with two leaves; left/right = 0/-1
            # mark leaf indices. Deeper trees would need a node table the runtime does not have.
            assert len(nodes) == 4 and len(leaves) == 2, "only stump cascades are supported"
            left, right, fidx, thr = int(nodes[0]), int(nodes[1]), int(nodes[2]), float(nodes[3])
            assert (left, right) == (0, -1), "unexpected stump node links"
            weak.append((fidx, thr, leaves[0], leaves[1]))
        assert int(stage.findtext("maxWeakCount")) == len(weak)
        stages.append((float(stage.findtext("stageThreshold")), weak))
    assert int(cascade.findtext("stageNum")) == len(stages)

    features = []
    for feat in cascade.find("features"):
        tilted = feat.findtext("tilted")
        assert tilted is None or int(tilted) == 0, "tilted features are not supported"
        rects = []
        for r in feat.find("rects"):
            x, y, w, h, wt = r.text.split()
            rects.append((int(x), int(y), int(w), int(h), float(wt)))
        assert 1 <= len(rects) <= 3, "OpenCV Haar features have at most 3 rectangles"
        for x, y, w, h, _ in rects:
            assert 0 <= x and 0 <= y and w > 0 and h > 0
            assert x + w <= window[0] and y + h <= window[1], "feature rectangle outside the window"
        features.append(rects)
    return {"window": window, "stages": stages, "features": features}


def encode(cascade):
    win_w, win_h = cascade["window"]
    assert 0 < win_w <= 255 and 0 < win_h <= 255, "window must fit the u8 rectangle coordinates"
    stages, features = cascade["stages"], cascade["features"]
    classifiers = [wc for _, weak in stages for wc in weak]
    for fidx, *_ in classifiers:
        assert 0 <= fidx < len(features), "feature index out of range"
    rects = [r for fidx, *_ in classifiers for r in features[fidx]]

    f32 = lambda xs: np.asarray(xs, "<f4").tobytes()
    u32 = lambda xs: np.asarray(xs, "<u4").tobytes()
    parts = [
        MAGIC,
        struct.pack("<6I", VERSION, win_w, win_h, len(stages), len(classifiers), len(rects)),
        u32([len(weak) for _, weak in stages]),
        f32([thr for thr, _ in stages]),
        u32([len(features[c[0]]) for c in classifiers]),
        f32([c[1] for c in classifiers]),
        f32([c[2] for c in classifiers]),
        f32([c[3] for c in classifiers]),
        np.asarray([r[:4] for r in rects], np.uint8).tobytes(),
        f32([r[4] for r in rects]),
    ]
    payload = b"".join(parts)
    return payload + struct.pack("<I", zlib.crc32(payload) & 0xFFFFFFFF)


def main(argv):
    xml_path = Path(argv[1]) if len(argv) > 1 else DEFAULT_XML
    out_path = Path(argv[2]) if len(argv) > 2 else DEFAULT_OUT
    cascade = parse_cascade(xml_path)
    blob = encode(cascade)
    n_stages, n_cls, n_rects = struct.unpack_from("<3I", blob, 16)
    assert len(blob) == 28 + 8 * n_stages + 16 * n_cls + 8 * n_rects + 4
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_bytes(blob)
    print(f"{xml_path.name}: window {cascade['window']}, {n_stages} stages, "
          f"{n_cls} stumps, {n_rects} rectangles -> {out_path} ({len(blob)} bytes)")


if __name__ == "__main__":
    main(sys.argv)
