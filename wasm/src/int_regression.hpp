// A linear map y = offset + diag(rowScale) * Q * x with int8 weights Q (k x n), evaluated in integers:
// x is rounded to 14-bit fixed point (x * 2^14, x in 0..1) and the int8 x int16 products are summed
// in int32. Integer sums are exact, so the WASM SIMD build (i32x4.dot_i16x8_s), the SSE2 build
// (pmaddwd) and the scalar build (-DAUMOTION_SCALAR) give the same bits, and the weights stay int8,
// 1 byte each, widened to 16 bits in registers as they are read: the SDM's five stages read 2.1 MB a
// fit (4.2 MB as int16, 8.4 MB as dequantised floats), and reading them is most of the regression's
// time.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace aumotion {

class IntRegression {
 public:
  static constexpr float kInputScale = 16384.0f;  // 2^14: inputs in [0, 1] -> 0..16384
  static constexpr int kChunk = 16;               // outputs summed together (4 SIMD registers)
  // q: k rows of n int8 weights (row-major), as stored in the model file. n must be even.
  void assign(const int8_t* q, const float* rowScale, const float* offset, int k, int n);
  // The per-call buffers, owned by the caller (one per thread: the weights are shared and const).
  struct Scratch {
    std::vector<int32_t> xq;   // fixed-point inputs, two per 32-bit word (little endian)
    std::vector<int32_t> acc;  // padded output sums
  };
  // Writes k outputs. Inputs are clamped to [0, 1]; the int32 sums cannot overflow while the inputs'
  // L1 norm stays under 1000 (127 * 16384 * 1000 < 2^31; 68 unit-L2 HOG blocks of 128: at most 769).
  void apply(const float* x, float* y, Scratch& scratch) const;

 private:
  int k_ = 0, kPad_ = 0, n_ = 0;
  // Chunk c (outputs 16c..16c+15, zero-padded), then feature pair p, then output: the weights of
  // inputs 2p and 2p+1 adjacent, as the pairwise multiply-add reads them once widened.
  std::vector<int8_t> pairs_;
  std::vector<float> scale_;   // rowScale / kInputScale
  std::vector<float> offset_;
};

}  // namespace aumotion
