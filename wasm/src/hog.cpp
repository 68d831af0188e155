#include "hog.hpp"

#include <cmath>

namespace aumotion {

void GrayPyramid::build(const GrayView& base) {
  views_[0] = base;
  levels_ = 1;
  while (levels_ < kMaxLevels) {
    const GrayView& src = views_[levels_ - 1];
    const int w = src.width / 2, h = src.height / 2;
    if (w < 8 || h < 8) break;
    GrayImage& dstImg = images_[levels_];
    dstImg.resize(w, h);
    uint8_t* dst = dstImg.data();
    for (int y = 0; y < h; ++y) {
      const uint8_t* r0 = src.data + size_t(2 * y) * src.stride;
      const uint8_t* r1 = r0 + src.stride;
      for (int x = 0; x < w; ++x)
        dst[y * w + x] = uint8_t((r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1] + 2) >> 2);
    }
    views_[levels_] = dstImg.view();
    ++levels_;
  }
}

HogExtractor::HogExtractor() {
  // Gaussian window with sigma = half the patch (SIFT's choice) de-emphasises the patch border.
  const float sigma = kHogGrid * 0.5f;
  const float cellSize = float(kHogGrid) / kHogCells;
  for (int v = 0; v < kHogGrid; ++v)
    for (int u = 0; u < kHogGrid; ++u) {
      const float du = u + 0.5f - kHogGrid * 0.5f, dv = v + 0.5f - kHogGrid * 0.5f;
      const float g = std::exp(-(du * du + dv * dv) / (2 * sigma * sigma));
      const float cu = (u + 0.5f) / cellSize - 0.5f, cv = (v + 0.5f) / cellSize - 0.5f;
      const int cu0 = int(std::floor(cu)), cv0 = int(std::floor(cv));
      const float fu = cu - float(cu0), fv = cv - float(cv0);
      Tap& tap = taps_[v * kHogGrid + u];
      for (int k = 0; k < 4; ++k) {
        const int cx = cu0 + (k & 1), cy = cv0 + (k >> 1);
        const bool inside = cx >= 0 && cx < kHogCells && cy >= 0 && cy < kHogCells;
        tap.cell[k] = inside ? (cy * kHogCells + cx) * kHogBins : kScratchCell;
        tap.weight[k] = g * ((k & 1) ? fu : 1.0f - fu) * ((k >> 1) ? fv : 1.0f - fv);
      }
    }
}

// Polynomial atan2 (max error ~0.0015 rad): ~4x cheaper than libm and identical in WASM/native.
// Written with selects, not branches, so the gradient loop that calls it vectorises (WASM SIMD,
// SSE): every lane does the same IEEE operations as the scalar code, so the results are identical.
static inline float fastAtan2(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const bool steep = ay > ax;
  const float mx = steep ? ay : ax, mn = steep ? ax : ay;
  const float a = mn / (mx == 0.0f ? 1.0f : mx), s = a * a;
  float r = ((-0.0464964749f * s + 0.15931422f) * s - 0.327622764f) * s * a + a;
  r = steep ? 1.57079637f - r : r;
  r = x < 0 ? 3.14159274f - r : r;
  r = y < 0 ? -r : r;
  return mx == 0.0f ? 0.0f : r;
}

// Samples an (S x S) grid centred on the landmark along the patch axes. When the whole grid is
// inside the image (the usual case) the clamping bilinear sampler is bypassed.
void HogExtractor::sample(const GrayView& img, Point2 centre, Point2 ux, Point2 uy) {
  constexpr int S = kHogGrid + 2;
  const float h = (S - 1) * 0.5f;
  const float x0 = centre.x - h * ux.x - h * uy.x, y0 = centre.y - h * ux.y - h * uy.y;
  float minX = x0, maxX = x0, minY = y0, maxY = y0;
  for (int k = 1; k < 4; ++k) {
    const float cx = x0 + ((k & 1) ? (S - 1) * ux.x : 0) + ((k >> 1) ? (S - 1) * uy.x : 0);
    const float cy = y0 + ((k & 1) ? (S - 1) * ux.y : 0) + ((k >> 1) ? (S - 1) * uy.y : 0);
    minX = std::fmin(minX, cx); maxX = std::fmax(maxX, cx);
    minY = std::fmin(minY, cy); maxY = std::fmax(maxY, cy);
  }
  const bool inside = minX >= 0 && minY >= 0 && maxX < img.width - 1 && maxY < img.height - 1;
  float* dst = samples_;
  for (int v = 0; v < S; ++v) {
    const float ov = v - h;
    float x = centre.x - h * ux.x + ov * uy.x, y = centre.y - h * ux.y + ov * uy.y;
    if (inside) {
      for (int u = 0; u < S; ++u, x += ux.x, y += ux.y) *dst++ = sampleBilinearInside(img, x, y);
    } else {
      for (int u = 0; u < S; ++u, x += ux.x, y += ux.y) *dst++ = sampleBilinear(img, x, y);
    }
  }
}

void HogExtractor::describe(const GrayView& img, Point2 centre, Point2 ux, Point2 uy, float* out) {
  constexpr int S = kHogGrid + 2;
  sample(img, centre, ux, uy);
  // Gradients, magnitudes and orientation bins for the whole grid first: a loop without stores
  // to shared cells, which the compiler vectorises; the voting below scatters and stays scalar.
  const float binScale = kHogBins / 6.28318548f;
  for (int v = 0; v < kHogGrid; ++v) {
    const float* row = samples_ + (v + 1) * S + 1;
    float* m0 = mag0_ + v * kHogGrid;
    float* m1 = mag1_ + v * kHogGrid;
    int* bin = bin_ + v * kHogGrid;
    for (int u = 0; u < kHogGrid; ++u) {
      const float gx = row[u + 1] - row[u - 1], gy = row[u + S] - row[u - S];
      const float mag = std::sqrt(gx * gx + gy * gy);
      const float b = (fastAtan2(gy, gx) + 3.14159274f) * binScale;
      const int bi = int(b);
      const float fb = b - float(bi);
      m1[u] = mag * fb;
      m0[u] = mag - m1[u];
      bin[u] = bi;
    }
  }
  for (float& v : hist_) v = 0.0f;
  for (int i = 0; i < kHogGrid * kHogGrid; ++i) {
    const int b0 = bin_[i] & (kHogBins - 1), b1 = (bin_[i] + 1) & (kHogBins - 1);
    const float m0 = mag0_[i], m1 = mag1_[i];
    const Tap& tap = taps_[i];
    for (int k = 0; k < 4; ++k) {
      float* cell = hist_ + tap.cell[k];
      cell[b0] += tap.weight[k] * m0;
      cell[b1] += tap.weight[k] * m1;
    }
  }
  for (int i = 0; i < kHogDims; ++i) out[i] = hist_[i];
  // SIFT normalisation: unit length, clip large gradients (illumination), unit length again.
  for (int pass = 0; pass < 2; ++pass) {
    float ss = 0;
    for (int i = 0; i < kHogDims; ++i) ss += out[i] * out[i];
    const float inv = 1.0f / std::sqrt(ss + 1e-6f);
    for (int i = 0; i < kHogDims; ++i) {
      float x = out[i] * inv;
      out[i] = (pass == 0 && x > 0.2f) ? 0.2f : x;
    }
  }
}

void HogExtractor::extract(const GrayPyramid& pyr, const Point2* points, int n, const Similarity& frame,
                           float patchSize, float* out) {
  const float pitch = patchSize * frame.scale() / kHogGrid;  // image pixels between grid samples
  int level = 0;
  while (level + 1 < pyr.levels() && pitch >= float(2 << level)) ++level;
  const float toLevel = 1.0f / float(1 << level);
  const GrayView& img = pyr.level(level);
  // Patch axes: canonical x/y directions scaled to one grid pitch, in level pixels.
  const float cs = frame.a / frame.scale(), sn = frame.b / frame.scale();
  const float step = pitch * toLevel;
  const Point2 ux{cs * step, sn * step}, uy{-sn * step, cs * step};
  for (int i = 0; i < n; ++i) {
    // Pixel-centre convention: level coordinate = (x + 0.5) / 2^L - 0.5.
    const Point2 c{(points[i].x + 0.5f) * toLevel - 0.5f, (points[i].y + 0.5f) * toLevel - 0.5f};
    describe(img, c, ux, uy, out + size_t(i) * kHogDims);
  }
}

}  // namespace aumotion
