// SIFT-like HOG descriptors sampled around landmarks in the shape's own similarity frame.
//
// Each landmark gets a square patch whose side is `patchSize` canonical units (the mean shape's
// units, where the outer eye corners are 1.0 apart), rotated and scaled with the current shape,
// so the descriptor does not change with face size or in-plane rotation. The patch is resampled
// on a 18x18 grid from the pyramid level whose pixel pitch matches the grid pitch (no aliasing
// for large patches), gradients from central differences on the inner 16x16, binned into 4x4
// cells x 8 signed orientations with bilinear spatial / linear orientation interpolation and a
// Gaussian window, then L2-normalised, clipped at 0.2 and renormalised (as in SIFT).
// The same code runs in the browser (WASM) and in training (native), so features match exactly.
#pragma once
#include <vector>
#include "geometry.hpp"
#include "image.hpp"

namespace aumotion {

constexpr int kHogGrid = 16;               // gradient samples per patch side
constexpr int kHogCells = 4;               // cells per patch side
constexpr int kHogBins = 8;                // signed orientation bins
constexpr int kHogDims = kHogCells * kHogCells * kHogBins;  // 128 per landmark

// Dyadic image pyramid, rebuilt per frame into reused buffers.
class GrayPyramid {
 public:
  static constexpr int kMaxLevels = 6;
  void build(const GrayView& base);
  // Only inside `region` of `base` (the pixels that are valid there): each level is computed where
  // its 2x2 blocks lie inside the level below's valid pixels (the same values as the whole pyramid's
  // there), and the rest is stale.
  void build(const GrayView& base, const PixelRect& region);
  int levels() const { return levels_; }
  const GrayView& level(int i) const { return views_[i]; }
  // Where level i holds the pyramid's true pixels (all of it after build(base)).
  const PixelRect& valid(int i) const { return valid_[i]; }

 private:
  GrayImage images_[kMaxLevels];  // level 0 is a view of the input, not a copy
  GrayView views_[kMaxLevels];
  PixelRect valid_[kMaxLevels];
  int levels_ = 0;
};

class HogExtractor {
 public:
  HogExtractor();
  // Writes n * kHogDims floats to `out`. `frame` maps canonical units to image pixels (its
  // rotation and scale orient the patches); `points` are the landmark positions in pixels.
  void extract(const GrayPyramid& pyr, const Point2* points, int n, const Similarity& frame, float patchSize,
               float* out);
  // True when a patch since the last clearLeftValid() needed pixels outside the pyramid's valid
  // region (a partial pyramid): its features are then meaningless and the caller must rebuild fully.
  bool leftValid() const { return leftValid_; }
  void clearLeftValid() { leftValid_ = false; }

 private:
  void sample(const GrayView& img, const PixelRect& valid, Point2 centre, Point2 ux, Point2 uy);
  void describe(const GrayView& img, const PixelRect& valid, Point2 centre, Point2 ux, Point2 uy, float* out);
  // Where each gradient sample votes: up to 4 cells inside the patch (offsets into hist_, in
  // floats), with bilinear x Gaussian weights; samples near the patch border vote into fewer.
  struct Tap {
    int count;
    int cell[4];
    float weight[4];
  };
  // A cell's 8 orientation bins and a 9th that collects bin 0's votes from bin 7's neighbour, so a
  // sample's two bins (b, b + 1) are always adjacent: one 2-float update per cell. Folded into bin 0
  // after the votes.
  static constexpr int kCellStride = kHogBins + 1;
  Tap taps_[kHogGrid * kHogGrid];
  float hist_[kHogCells * kHogCells * kCellStride];
  float samples_[(kHogGrid + 2) * (kHogGrid + 2)];
  // Per gradient sample: the magnitude split between its two orientation bins, and the lower bin.
  float mag0_[kHogGrid * kHogGrid];
  float mag1_[kHogGrid * kHogGrid];
  int bin_[kHogGrid * kHogGrid];
  bool leftValid_ = false;
};

}  // namespace aumotion
