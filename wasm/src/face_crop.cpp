#include "face_crop.hpp"

#include <cmath>

namespace aumotion {

namespace {
// Rigid points (nose bridge/tip, nostrils, eye corners) of the SDM mean shape, canonical units
// (outer eye corners 1 apart, shape centroid at 0). Fixed here, not read from the SDM model, so
// retraining the tracker does not silently change the AU model's input.
constexpr int kRigid[11] = {27, 28, 29, 30, 31, 33, 35, 36, 39, 42, 45};
constexpr float kTemplate[11][2] = {
    {0.0f, -0.4606f}, {0.0f, -0.3189f}, {0.0f, -0.1786f}, {0.0f, -0.0345f}, {-0.1654f, 0.0616f}, {0.0f, 0.1166f},
    {0.1654f, 0.0616f}, {-0.5f, -0.4393f}, {-0.2150f, -0.4205f}, {0.2150f, -0.4205f}, {0.5f, -0.4393f}};
// The crop spans x in [-0.95, 0.95] and y in [-0.85, 1.05] canonical units: brows to chin, jaw
// line included, with a small margin for head turns.
constexpr float kCropSide = 1.9f, kCropLeft = -0.95f, kCropTop = -0.85f;
}  // namespace

Similarity faceCropTransform(const Shape68& landmarks, int size) {
  Point2 tmpl[11], pts[11];
  for (int i = 0; i < 11; ++i) {
    // Template in crop pixels (pixel centres).
    tmpl[i] = {(kTemplate[i][0] - kCropLeft) / kCropSide * size - 0.5f, (kTemplate[i][1] - kCropTop) / kCropSide * size - 0.5f};
    pts[i] = landmarks.p[kRigid[i]];
  }
  return fitSimilarity(tmpl, pts, 11);
}

bool cropFace(const uint8_t* pixels, int width, int height, int channels, const Shape68& landmarks, int size,
              uint8_t* outRgb) {
  if (!pixels || !outRgb || width < 1 || height < 1 || (channels != 1 && channels != 4)) return false;
  if (size < kCropMinSize || size > kCropMaxSize) return false;
  for (const Point2& p : landmarks.p)
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
  const Similarity s = faceCropTransform(landmarks, size);
  const float maxX = float(width - 1), maxY = float(height - 1);
  for (int v = 0; v < size; ++v) {
    for (int u = 0; u < size; ++u) {
      const Point2 p = s.apply({float(u), float(v)});
      const float x = std::fmin(std::fmax(p.x, 0.0f), maxX), y = std::fmin(std::fmax(p.y, 0.0f), maxY);
      const int x0 = int(x), y0 = int(y);
      const int x1 = x0 + 1 < width ? x0 + 1 : x0, y1 = y0 + 1 < height ? y0 + 1 : y0;
      const float fx = x - float(x0), fy = y - float(y0);
      uint8_t* o = outRgb + (size_t(v) * size + u) * 3;
      for (int c = 0; c < 3; ++c) {
        const int ch = channels == 4 ? c : 0;
        auto px = [&](int xx, int yy) { return float(pixels[(size_t(yy) * width + xx) * channels + ch]); };
        const float top = px(x0, y0) + fx * (px(x1, y0) - px(x0, y0));
        const float bot = px(x0, y1) + fx * (px(x1, y1) - px(x0, y1));
        o[c] = uint8_t(top + fy * (bot - top) + 0.5f);
      }
    }
  }
  return true;
}

}  // namespace aumotion
