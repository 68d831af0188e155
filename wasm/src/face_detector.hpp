// Viola–Jones face detector running OpenCV's trained Haar cascade (haarcascade_frontalface_default,
// converted to models/face_detector.bin by models/tools/convert_haar.py).
//
// The evaluation reproduces OpenCV's CascadeClassifier::detectMultiScale for new-style stump
// cascades: the image (not the features) is rescaled per pyramid level, each 24x24 window is
// normalised by its standard deviation over the 1-pixel-inset window, stages reject early, and the
// raw hits are merged by OpenCV's groupRectangles. The only addition is an optional first
// downscale of large inputs (DetectOptions::maxInputSide), which is where the speed comes from.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "image.hpp"

namespace aumotion {

struct FaceBox {
  float x, y, w, h;  // input-image pixels
  float score;       // number of raw detections merged into this box (OpenCV's "neighbours")
};

struct DetectOptions {
  float scaleFactor = 1.1f;   // pyramid step between scales (> 1)
  int minNeighbors = 3;       // a box needs more than this many merged raw hits
  int minSize = 0;            // smallest face side in input pixels; 0 = 8% of the shorter side, >= 24
  int maxSize = 0;            // largest face side in input pixels; 0 = no limit
  float maxInputSide = 320;   // the input is first downscaled so its longer side is <= this (<= 0: never)
};

class FaceDetector {
 public:
  // Parses a face_detector.bin image. Returns false (and says why in *error) for anything that is
  // not a complete, consistent file; the detector is then empty. Never reads out of bounds.
  bool load(const uint8_t* bytes, size_t size, std::string* error);
  bool loaded() const { return !stages_.empty(); }

  // Finds faces; `out` is replaced by the boxes sorted by score, then size, descending.
  // Returns out.size(). Buffers are members, so a stream of equal-sized frames allocates nothing.
  int detect(const GrayView& img, const DetectOptions& opts, std::vector<FaceBox>& out);

 private:
  struct Stage {
    int count;
    float threshold;
  };
  struct Rect {
    int x, y, w, h;
    float weight;
  };
  struct Stump {
    int firstRect, rectCount;
    float threshold, left, right;
  };
  // A stump with its rectangles turned into integral-image offsets for one buffer stride.
  struct FastStump {
    int ofs[3][4];
    float weight[3];
    int intWeight[3];  // the same weights, used when all of them are small integers
    float threshold;
    float leaf[2];     // added when value < threshold (OpenCV's left leaf), else (right leaf)
  };
  struct IRect {
    int x, y, w, h;
  };

  bool parse(const uint8_t* bytes, size_t size, std::string* error);
  bool featureValuesAreExactInts() const;
  void compile(int stride);
  void scanLevel(int levelW, int levelH, float scale, int step);
  template <bool kIntWeights>
  int evalWindow(const uint32_t* sum, const uint32_t* sq) const;
  void groupCandidates(int minNeighbors, double eps);

  int winW_ = 0, winH_ = 0;
  bool intWeights_ = false;  // feature values are exact in int arithmetic (featureValuesAreExactInts)
  std::vector<Stage> stages_;
  std::vector<Stump> stumps_;
  std::vector<Rect> rects_;

  // Per-frame working state, reused across calls.
  int stride_ = 0;                   // integral-image row length the FastStumps were built for
  int normOfs_[4] = {0, 0, 0, 0};    // variance window (1-pixel inset) corners
  std::vector<FastStump> fast_;
  GrayImage work_, level_;
  // Resampling scratch: area taps (source, target, weight) and row accumulators of the first
  // downscale, and the bilinear column offsets/weights of the current pyramid level.
  std::vector<int> tapSrc_, tapDst_;
  std::vector<float> tapW_, rowAcc_;
  std::vector<int> colOfs_, colW_;
  std::vector<uint32_t> sum_, sqsum_;
  std::vector<IRect> candidates_, groups_;
  std::vector<int> labels_, counts_, parent_;
};

}  // namespace aumotion
