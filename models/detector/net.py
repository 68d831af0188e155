"""The face detector network: a BlazeFace-style backbone (3x3 depthwise + 1x1 blocks with residuals;
3x3, not BlazeFace's 5x5: onnxruntime-web runs 3x3 depthwise 3.6x faster, 1.9 vs 6.9 ms a 160x128 frame)
and anchor-free centre-heatmap heads at strides 8, 16 and 32 (CenterNet/YuNet-like).

Input: [1, 3, H, W] RGB scaled to [-1, 1] (H, W multiples of 32; 160x128 for a 4:3 frame).
Outputs per level (s8, s16, s32): [1, 7, H/s, W/s] =
  0      face-centre logit
  1, 2   box centre offset from the cell centre, in cells
  3, 4   log(box width / (4*s)), log(box height / (4*s))  (box = the 68-landmark box)
  5, 6   roll: (cos, sin) of the eye line angle (unnormalised)
"""
import sys
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from ort_optimize import optimize  # noqa: E402

STRIDES = (8, 16, 32)
OUT_CH = 7


class Blaze(nn.Module):
    def __init__(self, cin, cout, stride=1):
        super().__init__()
        self.stride = stride
        self.cin, self.cout = cin, cout
        self.dw = nn.Conv2d(cin, cin, 3, stride, 1, groups=cin)
        self.pw = nn.Conv2d(cin, cout, 1)
        self.bn = nn.BatchNorm2d(cout)
        self.skip = None
        if stride != 1 or cin != cout:
            self.skip = nn.Sequential(nn.MaxPool2d(stride, stride) if stride > 1 else nn.Identity(),
                                      nn.Conv2d(cin, cout, 1))

    def forward(self, x):
        y = self.bn(self.pw(self.dw(x)))
        s = x if self.skip is None else self.skip(x)
        return F.relu(y + s)


class FaceDetNet(nn.Module):
    def __init__(self, width=(16, 24, 32, 48, 64)):
        super().__init__()
        c0, c1, c2, c3, c4 = width
        self.stem = nn.Sequential(nn.Conv2d(3, c0, 3, 2, 1), nn.BatchNorm2d(c0), nn.ReLU())   # /2
        self.b2 = nn.Sequential(Blaze(c0, c1, 2), Blaze(c1, c1))                                 # /4
        self.b8 = nn.Sequential(Blaze(c1, c2, 2), Blaze(c2, c2), Blaze(c2, c2))                  # /8
        self.b16 = nn.Sequential(Blaze(c2, c3, 2), Blaze(c3, c3), Blaze(c3, c3))                 # /16
        self.b32 = nn.Sequential(Blaze(c3, c4, 2), Blaze(c4, c4), Blaze(c4, c4))                 # /32
        # top-down merge (upsample the coarser level into the finer one)
        self.lat16 = nn.Conv2d(c4, c3, 1)
        self.lat8 = nn.Conv2d(c3, c2, 1)
        self.m16 = Blaze(c3, c3)
        self.m8 = Blaze(c2, c2)
        self.h8 = nn.Conv2d(c2, OUT_CH, 3, 1, 1)
        self.h16 = nn.Conv2d(c3, OUT_CH, 3, 1, 1)
        self.h32 = nn.Conv2d(c4, OUT_CH, 3, 1, 1)
        for h in (self.h8, self.h16, self.h32):
            nn.init.normal_(h.weight, std=0.01)
            nn.init.zeros_(h.bias)
            h.bias.data[0] = -4.0

    def forward(self, x):
        x = self.b2(self.stem(x))
        f8 = self.b8(x)
        f16 = self.b16(f8)
        f32 = self.b32(f16)
        p16 = self.m16(f16 + F.interpolate(self.lat16(f32), scale_factor=2.0, mode="nearest"))
        p8 = self.m8(f8 + F.interpolate(self.lat8(p16), scale_factor=2.0, mode="nearest"))
        return self.h8(p8), self.h16(p16), self.h32(f32)


def fuse_bn(model):
    """Folds every BatchNorm into the preceding 1x1 conv (for export)."""
    import copy
    m = copy.deepcopy(model).eval()
    for mod in m.modules():
        if isinstance(mod, Blaze) and isinstance(mod.bn, nn.BatchNorm2d):
            _fold(mod.pw, mod.bn)
            mod.bn = nn.Identity()
    st = m.stem
    _fold(st[0], st[1])
    st[1] = nn.Identity()
    return m


def _fold(conv, bn):
    w = conv.weight.data
    b = conv.bias.data if conv.bias is not None else torch.zeros(w.shape[0])
    scale = bn.weight.data / torch.sqrt(bn.running_var + bn.eps)
    conv.weight.data = w * scale[:, None, None, None]
    conv.bias = nn.Parameter((b - bn.running_mean) * scale + bn.bias.data)


def export_onnx(model, path, h=128, w=160):
    m = fuse_bn(model)
    x = torch.zeros(1, 3, h, w)
    torch.onnx.export(m, x, str(path), input_names=["image"], output_names=["s8", "s16", "s32"],
                      dynamic_axes={"image": {2: "h", 3: "w"}, "s8": {2: "h8", 3: "w8"},
                                    "s16": {2: "h16", 3: "w16"}, "s32": {2: "h32", 3: "w32"}},
                      opset_version=13, do_constant_folding=True, dynamo=False)
    optimize(path)  # onnxruntime's graph optimisations baked in: a faster cold start, the same outputs
