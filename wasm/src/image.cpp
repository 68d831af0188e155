#include "image.hpp"

namespace aumotion {

void rgbaToGray(const uint8_t* rgba, int width, int height, GrayImage& out) {
  out.resize(width, height);
  uint8_t* dst = out.data();
  const size_t n = size_t(width) * size_t(height);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = rgba + 4 * i;
    // 0.299 R + 0.587 G + 0.114 B in 14-bit fixed point, rounded.
    dst[i] = uint8_t((p[0] * 4899 + p[1] * 9617 + p[2] * 1868 + 8192) >> 14);
  }
}

}  // namespace aumotion
