#include "int_regression.hpp"

#if defined(__wasm_simd128__) && !defined(AUMOTION_SCALAR)
#include <wasm_simd128.h>
#define AUMOTION_INT_WASM 1
#elif defined(__SSE2__) && !defined(AUMOTION_SCALAR)
#include <emmintrin.h>
#define AUMOTION_INT_SSE2 1
#endif

namespace aumotion {

void IntRegression::assign(const int8_t* q, const float* rowScale, const float* offset, int k, int n) {
  k_ = k;
  n_ = n;
  kPad_ = (k + kChunk - 1) / kChunk * kChunk;
  const int pairs = n / 2;
  pairs_.assign(std::size_t(pairs) * kPad_ * 2, 0);
  for (int r = 0; r < k; ++r)
    for (int p = 0; p < pairs; ++p) {
      int8_t* dst = pairs_.data() + (std::size_t(r / kChunk) * pairs + p) * 2 * kChunk + 2 * (r % kChunk);
      dst[0] = q[std::size_t(r) * n + 2 * p];
      dst[1] = q[std::size_t(r) * n + 2 * p + 1];
    }
  scale_.resize(k);
  offset_.assign(offset, offset + k);
  for (int r = 0; r < k; ++r) scale_[r] = rowScale[r] / kInputScale;
}

void IntRegression::apply(const float* x, float* y, Scratch& scratch) const {
  const int pairs = n_ / 2;
  // Sized once per fitter (the first call), so fitting allocates nothing per frame.
  if (scratch.xq.size() < std::size_t(pairs)) scratch.xq.resize(pairs);
  if (scratch.acc.size() < std::size_t(kPad_)) scratch.acc.resize(kPad_);
  int32_t* xq = scratch.xq.data();
  int32_t* sums = scratch.acc.data();
  // Round to fixed point, clamped to [0, 1] (NaN to 0: never an out-of-range conversion). The
  // clamped value is >= 0, so adding 0.5 and truncating rounds half up, in every build.
  for (int p = 0; p < pairs; ++p) {
    uint32_t word = 0;
    for (int h = 0; h < 2; ++h) {
      float v = x[2 * p + h];
      v = v >= 0.0f ? v : 0.0f;
      v = v <= 1.0f ? v : 1.0f;
      word |= uint32_t(int32_t(v * kInputScale + 0.5f)) << (16 * h);
    }
    xq[p] = int32_t(word);
  }
  // One chunk of 16 outputs at a time, its 4 sums of 4 in registers, its weights contiguous.
  for (int c = 0; c < kPad_ / kChunk; ++c) {
    const int8_t* w = pairs_.data() + std::size_t(c) * pairs * 2 * kChunk;
    int32_t* out = sums + c * kChunk;
#if AUMOTION_INT_WASM
    v128_t a0 = wasm_i32x4_splat(0), a1 = a0, a2 = a0, a3 = a0;
    for (int p = 0; p < pairs; ++p, w += 2 * kChunk) {
      const v128_t xp = wasm_i32x4_splat(xq[p]);
      const v128_t lo = wasm_v128_load(w), hi = wasm_v128_load(w + 16);  // outputs 0-7, 8-15
      a0 = wasm_i32x4_add(a0, wasm_i32x4_dot_i16x8(wasm_i16x8_extend_low_i8x16(lo), xp));
      a1 = wasm_i32x4_add(a1, wasm_i32x4_dot_i16x8(wasm_i16x8_extend_high_i8x16(lo), xp));
      a2 = wasm_i32x4_add(a2, wasm_i32x4_dot_i16x8(wasm_i16x8_extend_low_i8x16(hi), xp));
      a3 = wasm_i32x4_add(a3, wasm_i32x4_dot_i16x8(wasm_i16x8_extend_high_i8x16(hi), xp));
    }
    wasm_v128_store(out, a0);
    wasm_v128_store(out + 4, a1);
    wasm_v128_store(out + 8, a2);
    wasm_v128_store(out + 12, a3);
#elif AUMOTION_INT_SSE2
    // SSE2 has no sign extension of bytes: each byte unpacked beside itself, then shifted down 8.
    __m128i a0 = _mm_setzero_si128(), a1 = a0, a2 = a0, a3 = a0;
    for (int p = 0; p < pairs; ++p, w += 2 * kChunk) {
      const __m128i xp = _mm_set1_epi32(xq[p]);
      const __m128i lo = _mm_loadu_si128(reinterpret_cast<const __m128i*>(w));
      const __m128i hi = _mm_loadu_si128(reinterpret_cast<const __m128i*>(w + 16));
      a0 = _mm_add_epi32(a0, _mm_madd_epi16(_mm_srai_epi16(_mm_unpacklo_epi8(lo, lo), 8), xp));
      a1 = _mm_add_epi32(a1, _mm_madd_epi16(_mm_srai_epi16(_mm_unpackhi_epi8(lo, lo), 8), xp));
      a2 = _mm_add_epi32(a2, _mm_madd_epi16(_mm_srai_epi16(_mm_unpacklo_epi8(hi, hi), 8), xp));
      a3 = _mm_add_epi32(a3, _mm_madd_epi16(_mm_srai_epi16(_mm_unpackhi_epi8(hi, hi), 8), xp));
    }
    __m128i* ov = reinterpret_cast<__m128i*>(out);
    _mm_storeu_si128(ov, a0);
    _mm_storeu_si128(ov + 1, a1);
    _mm_storeu_si128(ov + 2, a2);
    _mm_storeu_si128(ov + 3, a3);
#else
    for (int r = 0; r < kChunk; ++r) out[r] = 0;
    for (int p = 0; p < pairs; ++p, w += 2 * kChunk) {
      const int32_t x0 = int16_t(uint32_t(xq[p]) & 0xffffu), x1 = int16_t(uint32_t(xq[p]) >> 16);
      for (int r = 0; r < kChunk; ++r) out[r] += w[2 * r] * x0 + w[2 * r + 1] * x1;
    }
#endif
  }
  for (int r = 0; r < k_; ++r) y[r] = offset_[r] + scale_[r] * float(sums[r]);
}

}  // namespace aumotion
