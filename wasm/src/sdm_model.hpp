// The Supervised Descent Method cascade (Xiong & De la Torre 2013) for 68 iBUG landmarks.
//
// Each stage maps HOG features at the current landmarks to a shape increment. Regression runs in
// the similarity frame of the current shape (fit of the mean shape onto it): the increment is
// predicted in canonical units and rotated/scaled back, so one linear map serves faces of every
// size and in-plane rotation, and the features need not encode pose. The increment is predicted
// in a rank-k basis of training increments (k << 136), which keeps the model small and fast:
//   delta_canonical = Basis * (diag(rowScale) * Wq * phi + offset),   Wq int8, k x (68*128),
// with Wq * phi summed in integers (phi rounded to 14-bit fixed point; int_regression.hpp): the same
// bits in every build, half the bytes of float weights.
//
// File format (little endian), version 1:
//   "AUSD" u32 version | u32 nPoints u32 nStages u32 hogDims | f32 mean[2n] | f32 boxPrior[6]
//   | per stage: f32 patchSize u32 k f32 basis[2n*k] f32 offset[k] f32 rowScale[k] i8 W[k*n*hogDims]
//   | f32 confBias f32 confPlattA f32 confPlattB f32 confThreshold f32 confW[n*hogDims]
//   | u32 crc32(all previous bytes)
#pragma once
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>
#include "geometry.hpp"
#include "hog.hpp"
#include "int_regression.hpp"

namespace aumotion {

constexpr int kNumLandmarks = 68;
constexpr int kFeatureDims = kNumLandmarks * kHogDims;

struct Shape68 {
  Point2 p[kNumLandmarks];
};

struct Box {
  float x = 0, y = 0, w = 0, h = 0;
};

// The bounding box of the landmarks.
inline Box landmarkBox(const Shape68& shape) {
  float x0 = shape.p[0].x, y0 = shape.p[0].y, x1 = x0, y1 = y0;
  for (const Point2& p : shape.p) {
    x0 = std::fmin(x0, p.x); y0 = std::fmin(y0, p.y);
    x1 = std::fmax(x1, p.x); y1 = std::fmax(y1, p.y);
  }
  return Box{x0, y0, x1 - x0, y1 - y0};
}

// Where the mean shape sits in a face box: centre offset and scale, in units of the box width.
struct BoxPrior {
  float dx = 0, dy = 0, scale = 1;
};

class SdmModel {
 public:
  struct Stage {
    float patchSize = 0;
    int rank = 0;
    std::vector<float> basis;    // 2n x k, row-major
    IntRegression regression;    // HOG features -> k coefficients (offset and row scales included)
  };

  bool load(const uint8_t* bytes, size_t size, std::string* error);
  bool loaded() const { return !stages_.empty(); }
  const Shape68& meanShape() const { return mean_; }
  const std::vector<Stage>& stages() const { return stages_; }
  const BoxPrior& gtBoxPrior() const { return boxPrior_[0]; }
  const BoxPrior& detectorBoxPrior() const { return boxPrior_[1]; }
  float confidenceThreshold() const { return confThreshold_; }
  // Probability that `features` (taken at the last stage) describe a correctly fitted face.
  float confidence(const float* features) const;

 private:
  bool parse(const uint8_t* bytes, size_t size, std::string* error);
  Shape68 mean_;
  BoxPrior boxPrior_[2];
  std::vector<Stage> stages_;
  std::vector<float> confW_;
  float confBias_ = 0, plattA_ = 1, plattB_ = 0, confThreshold_ = 0.5f;
};

// Runs the cascade; owns the feature buffers so fitting allocates nothing per frame.
class SdmFitter {
 public:
  explicit SdmFitter(const SdmModel& model) : model_(model), features_(kFeatureDims), coeffs_(256) {}
  // Mean shape placed in `box` with `prior`.
  Shape68 initialFromBox(const Box& box, const BoxPrior& prior) const;
  // Mean shape placed with the similarity of `previous` (tracking: keeps pose, resets expression).
  Shape68 initialFromShape(const Shape68& previous) const;
  // Refines `shape` in place through all stages; returns the confidence.
  float fit(const GrayPyramid& pyr, Shape68& shape);
  // True when the last fit read outside a partial pyramid's valid pixels (GrayPyramid::build with a
  // region): its result is meaningless, fit again on the whole frame.
  bool leftValid() const { return hog_.leftValid(); }
  Similarity frameOf(const Shape68& shape) const { return fitSimilarity(model_.meanShape().p, shape.p, kNumLandmarks); }

 private:
  void applyStage(const SdmModel::Stage& stage, const GrayPyramid& pyr, Shape68& shape);
  const SdmModel& model_;
  HogExtractor hog_;
  std::vector<float> features_;
  std::vector<float> coeffs_;
  IntRegression::Scratch scratch_;
};

}  // namespace aumotion
