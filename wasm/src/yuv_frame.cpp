#include "yuv_frame.hpp"

#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
#include <wasm_simd128.h>
#endif

namespace aumotion {

namespace {

// R = Y' + rv V', G = Y' - gu U' - gv V', B = Y' + bu U', with Y' = ky (Y - y0), U' = U - 128, V' = V - 128,
// all in Q14 fixed point (int32: |R| stays under 2^24). Coefficients from the standards' Kr, Kb (BT.601: 0.299, 0.114; BT.709: 0.2126,
// 0.0722); limited range scales Y by 255/219 and chroma by 255/224.
struct Coefficients {
  int32_t ky, y0, rv, gu, gv, bu;
};

constexpr int32_t q14(double x) { return int32_t(x * 16384.0 + (x < 0 ? -0.5 : 0.5)); }

constexpr Coefficients coefficients(double kr, double kb, bool fullRange) {
  const double kg = 1.0 - kr - kb;
  const double ky = fullRange ? 1.0 : 255.0 / 219.0, kc = fullRange ? 1.0 : 255.0 / 224.0;
  return {q14(ky), fullRange ? 0 : 16, q14(2.0 * (1.0 - kr) * kc), q14(2.0 * (1.0 - kb) * kb / kg * kc),
          q14(2.0 * (1.0 - kr) * kr / kg * kc), q14(2.0 * (1.0 - kb) * kc)};
}

constexpr Coefficients kBt601Limited = coefficients(0.299, 0.114, false), kBt601Full = coefficients(0.299, 0.114, true);
constexpr Coefficients kBt709Limited = coefficients(0.2126, 0.0722, false), kBt709Full = coefficients(0.2126, 0.0722, true);

inline uint8_t clamp8(int32_t q) {
  const int32_t v = (q + 8192) >> 14;
  return uint8_t(v < 0 ? 0 : (v > 255 ? 255 : v));
}

// Pixels [from, to) of one luma row with its chroma row: u and v advance `chromaStep` bytes per chroma sample
// (1 for I420's planes, 2 for NV12's interleaved plane).
void convertPixels(const uint8_t* y, const uint8_t* u, const uint8_t* v, int chromaStep, int from, int to, const Coefficients& c,
                   uint8_t* out) {
  for (int x = from; x < to; ++x) {
    const int k = (x >> 1) * chromaStep;
    const int32_t yy = (int32_t(y[x]) - c.y0) * c.ky, uu = int32_t(u[k]) - 128, vv = int32_t(v[k]) - 128;
    out[4 * x] = clamp8(yy + c.rv * vv);
    out[4 * x + 1] = clamp8(yy - c.gu * uu - c.gv * vv);
    out[4 * x + 2] = clamp8(yy + c.bu * uu);
    out[4 * x + 3] = 255;
  }
}

#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
// Columns [from, from + 8k) of a row (`from` even, k as many as fit before `to`), eight pixels at a time, with the scalar path's integer operations: the
// rounding shift, then saturating narrows that clamp to 0..255 exactly as clamp8. Returns the first column
// it did not do (~10x faster than the compiler's code for the scalar loop, which it does not vectorise).
int convertPixelsSimd(const uint8_t* y, const uint8_t* u, const uint8_t* v, bool nv12, int from, int to, const Coefficients& c,
                      uint8_t* out) {
  const v128_t ky = wasm_i32x4_splat(c.ky), y0 = wasm_i32x4_splat(c.y0), mid = wasm_i32x4_splat(128), half = wasm_i32x4_splat(8192);
  const v128_t rv = wasm_i32x4_splat(c.rv), gu = wasm_i32x4_splat(c.gu), gv = wasm_i32x4_splat(c.gv), bu = wasm_i32x4_splat(c.bu);
  const v128_t zero = wasm_i32x4_splat(0), alpha = wasm_i16x8_splat(255);
  const int end = from + ((to - from) & ~7);
  for (int x = from; x < end; x += 8) {
    const v128_t luma16 = wasm_u16x8_extend_low_u8x16(wasm_v128_load64_zero(y + x));
    const v128_t lumaLo = wasm_u32x4_extend_low_u16x8(luma16), lumaHi = wasm_u32x4_extend_high_u16x8(luma16);
    // Chroma samples x/2 .. x/2+3, each as two 32-bit lanes (its two pixels): [c0 c0 c1 c1], [c2 c2 c3 c3].
    v128_t uLo, uHi, vLo, vHi;
    if (nv12) {
      const v128_t uv = wasm_v128_load64_zero(u + x);  // u0 v0 u1 v1 u2 v2 u3 v3
      uLo = wasm_i8x16_shuffle(uv, zero, 0, 16, 16, 16, 0, 16, 16, 16, 2, 16, 16, 16, 2, 16, 16, 16);
      uHi = wasm_i8x16_shuffle(uv, zero, 4, 16, 16, 16, 4, 16, 16, 16, 6, 16, 16, 16, 6, 16, 16, 16);
      vLo = wasm_i8x16_shuffle(uv, zero, 1, 16, 16, 16, 1, 16, 16, 16, 3, 16, 16, 16, 3, 16, 16, 16);
      vHi = wasm_i8x16_shuffle(uv, zero, 5, 16, 16, 16, 5, 16, 16, 16, 7, 16, 16, 16, 7, 16, 16, 16);
    } else {
      const v128_t uq = wasm_v128_load32_zero(u + (x >> 1)), vq = wasm_v128_load32_zero(v + (x >> 1));
      uLo = wasm_i8x16_shuffle(uq, zero, 0, 16, 16, 16, 0, 16, 16, 16, 1, 16, 16, 16, 1, 16, 16, 16);
      uHi = wasm_i8x16_shuffle(uq, zero, 2, 16, 16, 16, 2, 16, 16, 16, 3, 16, 16, 16, 3, 16, 16, 16);
      vLo = wasm_i8x16_shuffle(vq, zero, 0, 16, 16, 16, 0, 16, 16, 16, 1, 16, 16, 16, 1, 16, 16, 16);
      vHi = wasm_i8x16_shuffle(vq, zero, 2, 16, 16, 16, 2, 16, 16, 16, 3, 16, 16, 16, 3, 16, 16, 16);
    }
    v128_t rgb[3][2];
    const v128_t luma[2] = {lumaLo, lumaHi}, us[2] = {uLo, uHi}, vs[2] = {vLo, vHi};
    for (int half4 = 0; half4 < 2; ++half4) {
      const v128_t yy = wasm_i32x4_add(wasm_i32x4_mul(wasm_i32x4_sub(luma[half4], y0), ky), half);
      const v128_t uu = wasm_i32x4_sub(us[half4], mid), vv = wasm_i32x4_sub(vs[half4], mid);
      rgb[0][half4] = wasm_i32x4_shr(wasm_i32x4_add(yy, wasm_i32x4_mul(rv, vv)), 14);
      rgb[1][half4] = wasm_i32x4_shr(wasm_i32x4_sub(wasm_i32x4_sub(yy, wasm_i32x4_mul(gu, uu)), wasm_i32x4_mul(gv, vv)), 14);
      rgb[2][half4] = wasm_i32x4_shr(wasm_i32x4_add(yy, wasm_i32x4_mul(bu, uu)), 14);
    }
    const v128_t r16 = wasm_i16x8_narrow_i32x4(rgb[0][0], rgb[0][1]), g16 = wasm_i16x8_narrow_i32x4(rgb[1][0], rgb[1][1]);
    const v128_t b16 = wasm_i16x8_narrow_i32x4(rgb[2][0], rgb[2][1]);
    const v128_t rg = wasm_u8x16_narrow_i16x8(r16, g16), ba = wasm_u8x16_narrow_i16x8(b16, alpha);  // R0..7 G0..7, B0..7 A0..7
    wasm_v128_store(out + 4 * x, wasm_i8x16_shuffle(rg, ba, 0, 8, 16, 24, 1, 9, 17, 25, 2, 10, 18, 26, 3, 11, 19, 27));
    wasm_v128_store(out + 4 * x + 16, wasm_i8x16_shuffle(rg, ba, 4, 12, 20, 28, 5, 13, 21, 29, 6, 14, 22, 30, 7, 15, 23, 31));
  }
  return end;
}
#endif

// Columns [from, to) of one row (`from` even).
void convertRow(const uint8_t* y, const uint8_t* u, const uint8_t* v, bool nv12, int from, int to, const Coefficients& c,
                uint8_t* out) {
#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
  from = convertPixelsSimd(y, u, v, nv12, from, to, c, out);
#endif
  convertPixels(y, u, v, nv12 ? 2 : 1, from, to, c, out);
}

}  // namespace

bool knownYuvFormat(const YuvFormat& f) {
  return (f.matrix == YuvMatrix::Bt601 || f.matrix == YuvMatrix::Bt709) && (f.layout == YuvLayout::I420 || f.layout == YuvLayout::NV12);
}

YuvPlanes yuvPlanes(YuvLayout layout, int w, int h) {
  const int cw = chromaSide(w);
  const size_t luma = size_t(w) * h, chroma = size_t(cw) * chromaSide(h);
  YuvPlanes p;
  if (layout == YuvLayout::I420) {
    p.count = 3;
    p.plane[0] = {0, w};
    p.plane[1] = {luma, cw};
    p.plane[2] = {luma + chroma, cw};
  } else if (layout == YuvLayout::NV12) {
    p.count = 2;
    p.plane[0] = {0, w};
    p.plane[1] = {luma, 2 * cw};
  }
  return p;
}

PixelRect yuvToRgba(const uint8_t* yuv, int w, int h, const YuvFormat& f, const PixelRect& region, uint8_t* rgba) {
  PixelRect r = region.clipped(w, h);
  r.x0 &= ~1;
  if (!knownYuvFormat(f) || r.x0 >= r.x1 || r.y0 >= r.y1) return PixelRect{};
  const Coefficients& c = f.matrix == YuvMatrix::Bt601 ? (f.fullRange ? kBt601Full : kBt601Limited)
                                                       : (f.fullRange ? kBt709Full : kBt709Limited);
  const bool nv12 = f.layout == YuvLayout::NV12;
  const YuvPlanes planes = yuvPlanes(f.layout, w, h);
  const uint8_t* planeY = yuv + planes.plane[0].offset;
  const uint8_t* planeU = yuv + planes.plane[1].offset;
  const uint8_t* planeV = nv12 ? planeU + 1 : yuv + planes.plane[2].offset;  // NV12: V beside each U
  const size_t lumaStride = size_t(planes.plane[0].stride), chromaStride = size_t(planes.plane[1].stride);
  for (int row = r.y0; row < r.y1; ++row) {
    const size_t crow = size_t(row >> 1) * chromaStride;
    convertRow(planeY + size_t(row) * lumaStride, planeU + crow, planeV + crow, nv12, r.x0, r.x1, c, rgba + size_t(row) * w * 4);
  }
  return r;
}

}  // namespace aumotion
