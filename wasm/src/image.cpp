#include "image.hpp"

#include <cstring>

namespace aumotion {

namespace {
// 0.299 R + 0.587 G + 0.114 B in 14-bit fixed point, rounded. One little-endian word per pixel (R in
// the low byte): a loop over words, which the compiler vectorises (WASM SIMD, SSE); byte loads with a
// stride of 4 it does not. Integer arithmetic, so every build gives the same bytes.
void grayRow(const uint8_t* rgba, int n, uint8_t* dst) {
  for (int i = 0; i < n; ++i) {
    uint32_t p;
    std::memcpy(&p, rgba + 4 * size_t(i), 4);
    dst[i] = uint8_t(((p & 255u) * 4899u + ((p >> 8) & 255u) * 9617u + ((p >> 16) & 255u) * 1868u + 8192u) >> 14);
  }
}
}  // namespace

void rgbaToGray(const uint8_t* rgba, int width, int height, GrayImage& out) {
  out.resize(width, height);
  grayRow(rgba, width * height, out.data());
}

void rgbaToGray(const uint8_t* rgba, int width, int height, GrayImage& out, const PixelRect& region) {
  out.resize(width, height);
  const PixelRect r = region.clipped(width, height);
  for (int y = r.y0; y < r.y1 && r.x0 < r.x1; ++y)
    grayRow(rgba + (size_t(y) * width + r.x0) * 4, r.x1 - r.x0, out.data() + size_t(y) * width + r.x0);
}

}  // namespace aumotion
