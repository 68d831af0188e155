#pragma once
// Decoded video frames in the decoder's own 4:2:0 layout -> the tracker's RGBA frame.
//
// Why: a browser's VideoFrame.copyTo(..., { format: 'RGBA' }) converts in the page's thread, ~2.7 ms for a
// 640x480 frame in headless Chromium, while copying its own I420 bytes takes ~0.2 ms; this conversion
// runs in the core instead, writing straight into the frame buffer (the page video export's hot loop,
// issue 15). The conversion is integer-exact (the same bytes from every build, SIMD or not).
#include <cstddef>
#include <cstdint>

#include "image.hpp"

namespace aumotion {

// Plane layouts (VideoFrame.format): I420 = Y, then U and V planes at half width and height; NV12 = Y,
// then one plane of interleaved U, V. Both tightly packed (stride = width, chroma stride = chroma width
// (x2 for NV12)): copyTo writes that layout when it is asked for it.
enum class YuvLayout : int { I420 = 1, NV12 = 2 };
// VideoColorSpace.matrix: 'smpte170m' / 'bt470bg' (BT.601, SD video) or 'bt709' (HD video).
enum class YuvMatrix : int { Bt601 = 1, Bt709 = 2 };

/** Chroma planes' side for a luma side (odd sides round up, as WebCodecs does). */
inline int chromaSide(int lumaSide) { return (lumaSide + 1) / 2; }

/** Bytes of a tightly packed 4:2:0 frame of w x h (either layout). */
inline size_t yuvFrameBytes(int w, int h) { return size_t(w) * h + 2 * size_t(chromaSide(w)) * chromaSide(h); }

// Where each plane of a tightly packed w x h frame starts and its row stride, in bytes: I420 Y, U, V;
// NV12 Y, UV. The converter reads the planes from here, and JavaScript asks the core for them
// (au_yuv_planes) to pass VideoFrame.copyTo as its `layout`, so the layout is written once.
struct YuvPlane {
  size_t offset = 0;
  int stride = 0;
};
struct YuvPlanes {
  int count = 0;  // 0 for an unknown layout
  YuvPlane plane[3];
};
YuvPlanes yuvPlanes(YuvLayout layout, int w, int h);

struct YuvFormat {
  YuvLayout layout = YuvLayout::I420;
  YuvMatrix matrix = YuvMatrix::Bt601;
  bool fullRange = false;  // Y and UV use 0..255 (JPEG-like) instead of video's 16..235 / 16..240
};

/** Whether the conversion knows this layout and matrix. */
bool knownYuvFormat(const YuvFormat& f);

/**
 * The pixels of `region` (clipped to the frame) of `yuv` (yuvFrameBytes(w, h) bytes) into the w x h RGBA
 * frame `rgba` (alpha 255); nothing else of `rgba` is written. Each chroma sample covers its 2 x 2 luma
 * pixels (nearest, as libyuv's I420ToARGB). A pixel's bytes do not depend on the region it is converted
 * in. Returns the region converted: clipped, its left edge rounded down to even (whole chroma samples).
 */
PixelRect yuvToRgba(const uint8_t* yuv, int w, int h, const YuvFormat& f, const PixelRect& region, uint8_t* rgba);

}  // namespace aumotion
