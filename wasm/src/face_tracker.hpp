// Per-frame face tracking: detect (first frame, after a loss) -> SDM fit/track -> confidence -> EPnP.
#pragma once
#include <string>
#include <vector>
#include "epnp.hpp"
#include "face_detector.hpp"
#include "sdm_model.hpp"

namespace aumotion {

struct TrackerOptions {
  // Confidence to accept a fit started from a detection, and to keep tracking (hysteresis: a face
  // being tracked may dip on a blink or a fast turn without being dropped).
  float acquireThreshold = -1;  // < 0: the model's calibrated threshold
  float keepThreshold = -1;     // < 0: 0.6 x the acquire threshold
  float minEyeDistance = 10;    // pixels; a smaller "face" is treated as lost
  // A tracked RGBA frame is converted to grey only within this many outer-eye distances of the last
  // landmark box (the largest patch reaches 0.28 beyond its landmark, and a fit moves landmarks well
  // under 0.5 between frames); a fit that needs more falls back to the whole frame, same result.
  float trackingRegionMargin = 0.8f;
  DetectOptions detect;
};

enum class TrackMode { None = 0, Detected = 1, Tracked = 2 };

struct FrameResult {
  bool face = false;
  TrackMode mode = TrackMode::None;
  float confidence = 0;
  Box box;  // bounding box of the 68 landmarks
  Shape68 landmarks;
  HeadPose pose{};
};

class FaceTracker {
 public:
  FaceTracker();
  bool loadSdm(const uint8_t* bytes, size_t size, std::string* error);
  bool loadDetector(const uint8_t* bytes, size_t size, std::string* error);
  bool ready() const { return sdm_.loaded() && detector_.loaded(); }
  TrackerOptions& options() { return options_; }
  void setIntrinsics(const CameraIntrinsics& k) { intrinsics_ = k; haveIntrinsics_ = true; }
  void reset() { tracking_ = false; }

  // One video frame: tracks from the previous frame when possible, else detects.
  const FrameResult& process(const GrayView& frame);
  // One fit from a given box (evaluation, or a caller with its own detector). No tracking state.
  const FrameResult& fitBox(const GrayView& frame, const Box& box, bool detectorPrior);
  // One video frame, tracking only: continues the tracked face and never runs the built-in
  // detector (no face when nothing is tracked or the face is lost). A caller with its own detector
  // (web/src/faceDetector.js) then calls acquire() on the same frame.
  const FrameResult& track(const GrayView& frame);
  // Starts tracking from caller boxes, best first: each the face's upright 68-landmark box, rolled by
  // its roll (radians, the eye line; 0 = upright) about the box centre. Fits from each and keeps the
  // first whose fit passes the acquire threshold, as a detection in process() would. No face (and
  // no tracking) when none passes.
  const FrameResult& acquire(const GrayView& frame, const Box* boxes, const float* rolls, int count);

  // Tracking from a frame that is grey only inside trackingRegion() (the caller converts just that
  // much of an RGBA frame: most of a 640x480 frame is not face). The same result as track() on the
  // whole frame, or null, leaving the tracker as it was, when this frame needs the whole frame: a
  // patch left the region, nothing is tracked, or the face is lost and `lostIsFinal` is false
  // (process() then detects on the whole frame).
  const FrameResult* trackInRegion(const GrayView& frame, const PixelRect& region, bool lostIsFinal);
  // The pixels a tracked frame's fit reads: the last face's landmark box plus
  // options().trackingRegionMargin. Valid while tracking.
  PixelRect trackingRegion(int width, int height) const;
  bool tracking() const { return tracking_; }
  const FrameResult& result() const { return result_; }

 private:
  static constexpr int kAcquireRefits = 2;  // fits after the first, per start, in acquireFrom()
  float acquireThreshold() const;
  float keepThreshold() const;
  bool plausible(const Shape68& shape, const GrayView& frame) const;
  bool trackPrevious(const GrayView& frame);
  bool detectAndFit(const GrayView& frame);
  bool acquireFrom(const GrayView& frame, Shape68 start);
  Shape68 initialFromRolledBox(const Box& box, float roll) const;
  void finish(const GrayView& frame, const Shape68& shape, float confidence, TrackMode mode);
  void solvePose(const GrayView& frame);

  SdmModel sdm_;
  FaceDetector detector_;
  SdmFitter fitter_;
  TrackerOptions options_;
  CameraIntrinsics intrinsics_{};
  bool haveIntrinsics_ = false;
  GrayPyramid pyramid_;
  std::vector<FaceBox> boxes_;
  bool tracking_ = false;
  Shape68 previous_;
  FrameResult result_;
  double object3d_[kNumLandmarks * 3];
  double image2d_[kNumLandmarks * 2];
};

}  // namespace aumotion
