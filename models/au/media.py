"""Decoding photos (Pillow) and videos (ffmpeg, rawvideo RGBA over a pipe)."""
import json
import subprocess
from fractions import Fraction

import numpy as np
from PIL import Image


def read_photo_rgba(path):
    """HxWx4 uint8 RGBA (alpha 255)."""
    rgb = np.asarray(Image.open(path).convert("RGB"))
    return np.ascontiguousarray(np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)]))


def probe(path):
    """(width, height, fps) of the first video stream."""
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-select_streams", "v:0", "-show_entries",
         "stream=width,height,r_frame_rate", "-of", "json", str(path)],
        check=True, capture_output=True, text=True).stdout
    s = json.loads(out)["streams"][0]
    return int(s["width"]), int(s["height"]), float(Fraction(s["r_frame_rate"]))


def iter_video_rgba(path, max_frames=None):
    """Yields (index, timestamp_ms, HxWx4 uint8 RGBA) for every frame (or the first
    max_frames), in order."""
    w, h, fps = probe(path)
    cmd = ["ffmpeg", "-v", "error", "-nostdin", "-i", str(path), "-map", "0:v:0"]
    if max_frames:
        cmd += ["-frames:v", str(int(max_frames))]
    cmd += ["-f", "rawvideo", "-pix_fmt", "rgba", "-vsync", "passthrough", "-"]
    n = w * h * 4
    with subprocess.Popen(cmd, stdout=subprocess.PIPE) as p:
        i = 0
        while True:
            buf = p.stdout.read(n)
            if len(buf) < n:
                break
            yield i, i * 1000.0 / fps, np.frombuffer(buf, np.uint8).reshape(h, w, 4)
            i += 1
        p.stdout.close()
        if p.wait() != 0:
            raise RuntimeError(f"ffmpeg failed on {path}")
