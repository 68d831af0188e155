#include "hog.hpp"

#include <cmath>
#include <cstring>
#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
#include <wasm_simd128.h>
#endif

namespace aumotion {

void GrayPyramid::build(const GrayView& base) { build(base, PixelRect{0, 0, base.width, base.height}); }

void GrayPyramid::build(const GrayView& base, const PixelRect& region) {
  views_[0] = base;
  valid_[0] = region.clipped(base.width, base.height);
  levels_ = 1;
  while (levels_ < kMaxLevels) {
    const GrayView& src = views_[levels_ - 1];
    const PixelRect& in = valid_[levels_ - 1];
    const int w = src.width / 2, h = src.height / 2;
    if (w < 8 || h < 8) break;
    GrayImage& dstImg = images_[levels_];
    dstImg.resize(w, h);
    uint8_t* dst = dstImg.data();
    // The level's pixels whose 2x2 blocks lie inside the level below's valid region.
    const PixelRect out{(in.x0 + 1) / 2, (in.y0 + 1) / 2, in.x1 / 2 < w ? in.x1 / 2 : w, in.y1 / 2 < h ? in.y1 / 2 : h};
    for (int y = out.y0; y < out.y1; ++y) {
      const uint8_t* r0 = src.data + size_t(2 * y) * src.stride;
      const uint8_t* r1 = r0 + src.stride;
      uint8_t* row = dst + size_t(y) * w;
      // Each 2x2 block read as two 16-bit words: a loop the compiler vectorises (byte pairs at a
      // stride of 2 it does not). Integer arithmetic: every build gives the same bytes.
      for (int x = out.x0; x < out.x1; ++x) {
        uint16_t a, b;
        std::memcpy(&a, r0 + 2 * x, 2);
        std::memcpy(&b, r1 + 2 * x, 2);
        row[x] = uint8_t(((a & 255u) + (a >> 8) + (b & 255u) + (b >> 8) + 2u) >> 2);
      }
    }
    views_[levels_] = dstImg.view();
    valid_[levels_] = out;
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
      tap.count = 0;
      for (int k = 0; k < 4; ++k) {
        const int cx = cu0 + (k & 1), cy = cv0 + (k >> 1);
        if (cx < 0 || cx >= kHogCells || cy < 0 || cy >= kHogCells) continue;
        tap.cell[tap.count] = (cy * kHogCells + cx) * kCellStride;
        tap.weight[tap.count] = g * ((k & 1) ? fu : 1.0f - fu) * ((k >> 1) ? fv : 1.0f - fv);
        ++tap.count;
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

#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
// Four bilinear samples at once (all inside the image): the same IEEE operations per lane as
// sampleBilinearInside, so the samples are bit-identical to the scalar path's. WASM has no
// gather, so the four 2x2 neighbourhoods are read as 16-bit pairs straight into their lanes.
static inline void sampleFourInside(const GrayView& img, const float* xs, const float* ys, float* dst) {
  const v128_t x = wasm_v128_load(xs), y = wasm_v128_load(ys);
  const v128_t xi = wasm_i32x4_trunc_sat_f32x4(x), yi = wasm_i32x4_trunc_sat_f32x4(y);
  const v128_t fx = wasm_f32x4_sub(x, wasm_f32x4_convert_i32x4(xi));
  const v128_t fy = wasm_f32x4_sub(y, wasm_f32x4_convert_i32x4(yi));
  const v128_t off = wasm_i32x4_add(wasm_i32x4_mul(yi, wasm_i32x4_splat(img.stride)), xi);
  const uint8_t* base = img.data;
  const size_t stride = size_t(img.stride);
  const uint8_t* p0 = base + wasm_i32x4_extract_lane(off, 0);
  const uint8_t* p1 = base + wasm_i32x4_extract_lane(off, 1);
  const uint8_t* p2 = base + wasm_i32x4_extract_lane(off, 2);
  const uint8_t* p3 = base + wasm_i32x4_extract_lane(off, 3);
  v128_t top16 = wasm_i32x4_splat(0), bot16 = top16;
  top16 = wasm_v128_load16_lane(p0, top16, 0);
  top16 = wasm_v128_load16_lane(p1, top16, 1);
  top16 = wasm_v128_load16_lane(p2, top16, 2);
  top16 = wasm_v128_load16_lane(p3, top16, 3);
  bot16 = wasm_v128_load16_lane(p0 + stride, bot16, 0);
  bot16 = wasm_v128_load16_lane(p1 + stride, bot16, 1);
  bot16 = wasm_v128_load16_lane(p2 + stride, bot16, 2);
  bot16 = wasm_v128_load16_lane(p3 + stride, bot16, 3);
  top16 = wasm_u32x4_extend_low_u16x8(top16);
  bot16 = wasm_u32x4_extend_low_u16x8(bot16);
  const v128_t lo = wasm_i32x4_splat(255);
  const v128_t p00 = wasm_f32x4_convert_i32x4(wasm_v128_and(top16, lo));
  const v128_t p01 = wasm_f32x4_convert_i32x4(wasm_u32x4_shr(top16, 8));
  const v128_t p10 = wasm_f32x4_convert_i32x4(wasm_v128_and(bot16, lo));
  const v128_t p11 = wasm_f32x4_convert_i32x4(wasm_u32x4_shr(bot16, 8));
  const v128_t top = wasm_f32x4_add(p00, wasm_f32x4_mul(fx, wasm_f32x4_sub(p01, p00)));
  const v128_t bot = wasm_f32x4_add(p10, wasm_f32x4_mul(fx, wasm_f32x4_sub(p11, p10)));
  wasm_v128_store(dst, wasm_f32x4_add(top, wasm_f32x4_mul(fy, wasm_f32x4_sub(bot, top))));
}
#endif

// Samples an (S x S) grid centred on the landmark along the patch axes. When the whole grid is
// inside the image (the usual case) the clamping bilinear sampler is bypassed.
void HogExtractor::sample(const GrayView& img, const PixelRect& valid, Point2 centre, Point2 ux, Point2 uy) {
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
  const bool inside = minX >= valid.x0 && minY >= valid.y0 && maxX < valid.x1 - 1 && maxY < valid.y1 - 1;
  if (!inside && !valid.covers(img.width, img.height)) {
    // A partial pyramid (a tracked frame's region): the clamping sampler must still read only valid
    // pixels, i.e. the patch may leave the region only where the region reaches the frame's edge.
    const bool xOk = std::fmax(minX, 0.0f) >= float(valid.x0) &&
                     (valid.x1 >= img.width || std::fmin(maxX, float(img.width - 1)) < float(valid.x1 - 1));
    const bool yOk = std::fmax(minY, 0.0f) >= float(valid.y0) &&
                     (valid.y1 >= img.height || std::fmin(maxY, float(img.height - 1)) < float(valid.y1 - 1));
    if (!(xOk && yOk)) leftValid_ = true;
  }
  float* dst = samples_;
  for (int v = 0; v < S; ++v) {
    const float ov = v - h;
    float x = centre.x - h * ux.x + ov * uy.x, y = centre.y - h * ux.y + ov * uy.y;
    if (!inside) {
      for (int u = 0; u < S; ++u, x += ux.x, y += ux.y) *dst++ = sampleBilinear(img, x, y);
      continue;
    }
#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
    // The row's coordinates by the same running sums as the scalar loop (identical bits), then
    // the samples four at a time.
    float xs[S], ys[S];
    for (int u = 0; u < S; ++u, x += ux.x, y += ux.y) {
      xs[u] = x;
      ys[u] = y;
    }
    constexpr int kVector = S / 4 * 4;
    for (int u = 0; u < kVector; u += 4) sampleFourInside(img, xs + u, ys + u, dst + u);
    for (int u = kVector; u < S; ++u) dst[u] = sampleBilinearInside(img, xs[u], ys[u]);
    dst += S;
#else
    for (int u = 0; u < S; ++u, x += ux.x, y += ux.y) *dst++ = sampleBilinearInside(img, x, y);
#endif
  }
}

void HogExtractor::describe(const GrayView& img, const PixelRect& valid, Point2 centre, Point2 ux, Point2 uy,
                            float* out) {
  constexpr int S = kHogGrid + 2;
  sample(img, valid, centre, ux, uy);
  // Gradients, magnitudes and orientation bins for the whole grid first: a loop without stores
  // to shared cells, which the compiler vectorises; the voting below scatters, one cell at a time.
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
    const Tap& tap = taps_[i];
    const int b = bin_[i] & (kHogBins - 1);
#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
    // Both bins in one 64-bit load, multiply-add and store (lanes 0 and 1: the scalar operations).
    const v128_t m = wasm_f32x4_make(mag0_[i], mag1_[i], 0.0f, 0.0f);
    for (int k = 0; k < tap.count; ++k) {
      float* cell = hist_ + tap.cell[k] + b;
      const v128_t sum = wasm_f32x4_add(wasm_v128_load64_zero(cell), wasm_f32x4_mul(wasm_f32x4_splat(tap.weight[k]), m));
      wasm_v128_store64_lane(cell, sum, 0);
    }
#else
    const float m0 = mag0_[i], m1 = mag1_[i];
    for (int k = 0; k < tap.count; ++k) {
      float* cell = hist_ + tap.cell[k] + b;
      cell[0] += tap.weight[k] * m0;
      cell[1] += tap.weight[k] * m1;
    }
#endif
  }
  for (int c = 0; c < kHogCells * kHogCells; ++c) {
    const float* cell = hist_ + c * kCellStride;
    out[c * kHogBins] = cell[0] + cell[kHogBins];
    for (int k = 1; k < kHogBins; ++k) out[c * kHogBins + k] = cell[k];
  }
  // SIFT normalisation: unit length, clip large gradients (illumination), unit length again.
  for (int pass = 0; pass < 2; ++pass) {
    // Four running sums (i mod 4), then added pairwise: a fixed order that the compiler can keep in
    // one SIMD register, so every build sums the same way.
    float ss4[4] = {0, 0, 0, 0};
    for (int i = 0; i < kHogDims; i += 4)
      for (int k = 0; k < 4; ++k) ss4[k] += out[i + k] * out[i + k];
    const float ss = (ss4[0] + ss4[1]) + (ss4[2] + ss4[3]);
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
    describe(img, pyr.valid(level), c, ux, uy, out + size_t(i) * kHogDims);
  }
}

}  // namespace aumotion
