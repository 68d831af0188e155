// Grayscale image views and sampling shared by the detector, the HOG features and the tracker.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace aumotion {

struct Point2 {
  float x = 0, y = 0;
};

// A pixel rectangle [x0, x1) x [y0, y1).
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool covers(int width, int height) const { return x0 <= 0 && y0 <= 0 && x1 >= width && y1 >= height; }
  // The part inside a width x height frame.
  PixelRect clipped(int width, int height) const {
    return PixelRect{x0 > 0 ? x0 : 0, y0 > 0 ? y0 : 0, x1 < width ? x1 : width, y1 < height ? y1 : height};
  }
};

// A non-owning view of an 8-bit grayscale image (row-major, `stride` bytes per row).
struct GrayView {
  const uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  int stride = 0;
  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
};

// An owning grayscale image whose buffer is reused across frames (no per-frame allocation once sized).
class GrayImage {
 public:
  void resize(int width, int height) {
    width_ = width;
    height_ = height;
    if (pixels_.size() < size_t(width) * size_t(height)) pixels_.resize(size_t(width) * size_t(height));
  }
  uint8_t* data() { return pixels_.data(); }
  GrayView view() const { return GrayView{pixels_.data(), width_, height_, width_}; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  std::vector<uint8_t> pixels_;
  int width_ = 0, height_ = 0;
};

// RGBA (4 bytes/pixel) to luma with the BT.601 integer weights OpenCV uses, so detector
// thresholds trained in OpenCV keep their meaning.
void rgbaToGray(const uint8_t* rgba, int width, int height, GrayImage& out);
// The same, only inside `region` (clipped to the frame): `out` is sized for the whole frame, and its
// pixels outside the region are left as they were.
void rgbaToGray(const uint8_t* rgba, int width, int height, GrayImage& out, const PixelRect& region);

// Bilinear sample with border clamping; coordinates are pixel centres (0,0 = first pixel).
inline float sampleBilinear(const GrayView& img, float x, float y) {
  // Written so NaN clamps to 0 too: a degenerate shape must never turn into an out-of-range index.
  if (!(x >= 0)) x = 0;
  if (!(y >= 0)) y = 0;
  const float maxX = float(img.width - 1), maxY = float(img.height - 1);
  if (!(x <= maxX)) x = maxX;
  if (!(y <= maxY)) y = maxY;
  int x0 = int(x), y0 = int(y);
  int x1 = x0 + 1 < img.width ? x0 + 1 : x0;
  int y1 = y0 + 1 < img.height ? y0 + 1 : y0;
  float fx = x - float(x0), fy = y - float(y0);
  const uint8_t* r0 = img.data + size_t(y0) * img.stride;
  const uint8_t* r1 = img.data + size_t(y1) * img.stride;
  float top = r0[x0] + fx * (float(r0[x1]) - float(r0[x0]));
  float bot = r1[x0] + fx * (float(r1[x1]) - float(r1[x0]));
  return top + fy * (bot - top);
}

// Bilinear sample for coordinates known to satisfy 0 <= x < width-1 and 0 <= y < height-1.
inline float sampleBilinearInside(const GrayView& img, float x, float y) {
  const int x0 = int(x), y0 = int(y);
  const float fx = x - float(x0), fy = y - float(y0);
  const uint8_t* r0 = img.data + size_t(y0) * img.stride + x0;
  const uint8_t* r1 = r0 + img.stride;
  const float top = r0[0] + fx * (float(r0[1]) - float(r0[0]));
  const float bot = r1[0] + fx * (float(r1[1]) - float(r1[0]));
  return top + fy * (bot - top);
}

}  // namespace aumotion
