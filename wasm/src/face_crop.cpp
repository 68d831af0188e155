#include "face_crop.hpp"

#include <cmath>
#include <cstddef>
#include <cstring>
#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
#include <wasm_simd128.h>
#endif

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

namespace {

// One output pixel's source position: the four neighbours' byte offsets (of pixel (x0, y0), (x1, y0),
// (x0, y1), (x1, y1), border clamped) and the bilinear fractions.
struct Tap {
  size_t o00, o01, o10, o11;
  float fx, fy;
};

inline Tap tapAt(const Similarity& s, int u, int v, int width, int height, int channels) {
  const float maxX = float(width - 1), maxY = float(height - 1);
  const Point2 p = s.apply({float(u), float(v)});
  // Comparisons, not std::fmin/fmax: those are library calls in WASM (NaN rules), and this runs for
  // every crop pixel. Same values, NaN included (it clamps to 0).
  const float x = !(p.x > 0.0f) ? 0.0f : (p.x < maxX ? p.x : maxX);
  const float y = !(p.y > 0.0f) ? 0.0f : (p.y < maxY ? p.y : maxY);
  const int x0 = int(x), y0 = int(y);
  const int x1 = x0 + 1 < width ? x0 + 1 : x0, y1 = y0 + 1 < height ? y0 + 1 : y0;
  const size_t r0 = size_t(y0) * width, r1 = size_t(y1) * width;
  return {(r0 + x0) * channels, (r0 + x1) * channels, (r1 + x0) * channels, (r1 + x1) * channels,
          x - float(x0), y - float(y0)};
}

// The bilinear value of one channel, rounded: the same float operations in every path below, so the
// SIMD crop is byte-identical to the scalar one (tests/core-parity.test.js).
inline uint8_t blend(const uint8_t* px, const Tap& t) {
  const float p00 = px[t.o00], p01 = px[t.o01], p10 = px[t.o10], p11 = px[t.o11];
  const float top = p00 + t.fx * (p01 - p00);
  const float bot = p10 + t.fx * (p11 - p10);
  return uint8_t(top + t.fy * (bot - top) + 0.5f);
}

#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
// Columns [0, size & ~3) of crop row v, four output pixels at a time (one per lane), with the scalar
// path's float operations in the same order (tapAt, blend), so the bytes are identical. Returns the
// first column it did not do.
int cropRgbaRowSimd(const uint8_t* rgba, int width, int height, const Similarity& s, int size, int v, uint8_t* row) {
  const v128_t a = wasm_f32x4_splat(s.a), b = wasm_f32x4_splat(s.b), tx = wasm_f32x4_splat(s.tx), ty = wasm_f32x4_splat(s.ty);
  const v128_t zero = wasm_f32x4_splat(0.0f), half = wasm_f32x4_splat(0.5f);
  const v128_t maxX = wasm_f32x4_splat(float(width - 1)), maxY = wasm_f32x4_splat(float(height - 1));
  const v128_t lastX = wasm_i32x4_splat(width - 1), lastY = wasm_i32x4_splat(height - 1), one = wasm_i32x4_splat(1);
  const v128_t w = wasm_i32x4_splat(width), byte = wasm_i32x4_splat(255);
  // Bytes 0-2 of each lane's packed RGB (R | G << 8 | B << 16) -> 12 contiguous bytes.
  const v128_t pack = wasm_i8x16_const(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, 0, 0, 0, 0);
  const int full = size & ~3;
  const v128_t fv = wasm_f32x4_splat(float(v));
  for (int u = 0; u < full; u += 4) {
    const v128_t fu = wasm_f32x4_make(float(u), float(u + 1), float(u + 2), float(u + 3));
    // p = s.apply(u, v); clamped as !(p > 0) ? 0 : min(p, max)
    const v128_t px = wasm_f32x4_add(wasm_f32x4_sub(wasm_f32x4_mul(a, fu), wasm_f32x4_mul(b, fv)), tx);
    const v128_t py = wasm_f32x4_add(wasm_f32x4_add(wasm_f32x4_mul(b, fu), wasm_f32x4_mul(a, fv)), ty);
    const v128_t x = wasm_v128_bitselect(wasm_v128_bitselect(px, maxX, wasm_f32x4_lt(px, maxX)), zero, wasm_f32x4_gt(px, zero));
    const v128_t y = wasm_v128_bitselect(wasm_v128_bitselect(py, maxY, wasm_f32x4_lt(py, maxY)), zero, wasm_f32x4_gt(py, zero));
    const v128_t x0 = wasm_i32x4_trunc_sat_f32x4(x), y0 = wasm_i32x4_trunc_sat_f32x4(y);
    const v128_t fx = wasm_f32x4_sub(x, wasm_f32x4_convert_i32x4(x0)), fy = wasm_f32x4_sub(y, wasm_f32x4_convert_i32x4(y0));
    const v128_t dx = wasm_v128_and(wasm_i32x4_lt(x0, lastX), one);  // x1 = x0 + 1 inside the frame, else x0
    const v128_t r0 = wasm_i32x4_mul(y0, w);
    const v128_t r1 = wasm_i32x4_add(r0, wasm_v128_and(wasm_i32x4_lt(y0, lastY), w));
    const v128_t i00 = wasm_i32x4_add(r0, x0), i10 = wasm_i32x4_add(r1, x0);
    const v128_t i01 = wasm_i32x4_add(i00, dx), i11 = wasm_i32x4_add(i10, dx);
    auto gather = [rgba](v128_t idx) {
      uint32_t q[4];
      std::memcpy(&q[0], rgba + size_t(uint32_t(wasm_i32x4_extract_lane(idx, 0))) * 4, 4);
      std::memcpy(&q[1], rgba + size_t(uint32_t(wasm_i32x4_extract_lane(idx, 1))) * 4, 4);
      std::memcpy(&q[2], rgba + size_t(uint32_t(wasm_i32x4_extract_lane(idx, 2))) * 4, 4);
      std::memcpy(&q[3], rgba + size_t(uint32_t(wasm_i32x4_extract_lane(idx, 3))) * 4, 4);
      return wasm_v128_load(q);
    };
    const v128_t q00 = gather(i00), q01 = gather(i01), q10 = gather(i10), q11 = gather(i11);
    v128_t packed = wasm_i32x4_splat(0);
    for (int c = 0; c < 3; ++c) {
      auto chan = [&](v128_t q) { return wasm_f32x4_convert_i32x4(wasm_v128_and(wasm_u32x4_shr(q, 8 * c), byte)); };
      const v128_t p00 = chan(q00), p01 = chan(q01), p10 = chan(q10), p11 = chan(q11);
      const v128_t top = wasm_f32x4_add(p00, wasm_f32x4_mul(fx, wasm_f32x4_sub(p01, p00)));
      const v128_t bot = wasm_f32x4_add(p10, wasm_f32x4_mul(fx, wasm_f32x4_sub(p11, p10)));
      const v128_t val = wasm_f32x4_add(wasm_f32x4_add(top, wasm_f32x4_mul(fy, wasm_f32x4_sub(bot, top))), half);
      packed = wasm_v128_or(packed, wasm_i32x4_shl(wasm_i32x4_trunc_sat_f32x4(val), 8 * c));  // in [0, 255.5]
    }
    const v128_t rgb = wasm_i8x16_swizzle(packed, pack);
    uint8_t* o = row + size_t(u) * 3;
    wasm_v128_store64_lane(o, rgb, 0);
    wasm_v128_store32_lane(o + 8, rgb, 2);
  }
  return full;
}
#endif

// RGBA -> RGB: WASM SIMD does most of each row, the scalar pixel the rest (all of it elsewhere).
void cropRgba(const uint8_t* rgba, int width, int height, const Similarity& s, int size, uint8_t* out) {
  for (int v = 0; v < size; ++v) {
    uint8_t* row = out + size_t(v) * size * 3;
#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
    int u = cropRgbaRowSimd(rgba, width, height, s, size, v, row);
#else
    int u = 0;
#endif
    for (; u < size; ++u) {
      const Tap t = tapAt(s, u, v, width, height, 4);
      uint8_t* o = row + size_t(u) * 3;
      for (int c = 0; c < 3; ++c) o[c] = blend(rgba + c, t);
    }
  }
}

// Gray frames: the one channel in all three of R, G, B.
void cropGray(const uint8_t* gray, int width, int height, const Similarity& s, int size, uint8_t* out) {
  for (int v = 0; v < size; ++v) {
    for (int u = 0; u < size; ++u) {
      const uint8_t g = blend(gray, tapAt(s, u, v, width, height, 1));
      uint8_t* o = out + (size_t(v) * size + u) * 3;
      o[0] = o[1] = o[2] = g;
    }
  }
}

}  // namespace

PixelRect cropFootprint(const Shape68& landmarks, int size) {
  constexpr int kAll = 1 << 30;
  for (const Point2& p : landmarks.p)
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return PixelRect{-kAll, -kAll, kAll, kAll};
  const Similarity s = faceCropTransform(landmarks, size);
  float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
  for (const Point2 corner : {Point2{0, 0}, Point2{float(size - 1), 0}, Point2{0, float(size - 1)}, Point2{float(size - 1), float(size - 1)}}) {
    const Point2 q = s.apply(corner);
    x0 = std::fmin(x0, q.x), y0 = std::fmin(y0, q.y), x1 = std::fmax(x1, q.x), y1 = std::fmax(y1, q.y);
  }
  const auto clampInt = [](float v) { return int(std::fmax(-float(kAll), std::fmin(float(kAll), v))); };
  return PixelRect{clampInt(std::floor(x0)) - 1, clampInt(std::floor(y0)) - 1, clampInt(std::ceil(x1)) + 2, clampInt(std::ceil(y1)) + 2};
}

bool cropFace(const uint8_t* pixels, int width, int height, int channels, const Shape68& landmarks, int size,
              uint8_t* outRgb) {
  if (!pixels || !outRgb || width < 1 || height < 1 || (channels != 1 && channels != 4)) return false;
  if (size < kCropMinSize || size > kCropMaxSize) return false;
  for (const Point2& p : landmarks.p)
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
  const Similarity s = faceCropTransform(landmarks, size);
  if (channels == 4) {
    cropRgba(pixels, width, height, s, size, outRgb);
  } else {
    cropGray(pixels, width, height, s, size, outRgb);
  }
  return true;
}

}  // namespace aumotion
