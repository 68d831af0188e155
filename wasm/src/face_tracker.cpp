#include "face_tracker.hpp"

#include <cmath>

namespace aumotion {

FaceTracker::FaceTracker() : fitter_(sdm_) {
  for (int i = 0; i < kNumLandmarks * 3; ++i) object3d_[i] = kMeanFace3d[i];
}

bool FaceTracker::loadSdm(const uint8_t* bytes, size_t size, std::string* error) {
  tracking_ = false;
  return sdm_.load(bytes, size, error);
}

bool FaceTracker::loadDetector(const uint8_t* bytes, size_t size, std::string* error) {
  return detector_.load(bytes, size, error);
}

float FaceTracker::acquireThreshold() const {
  return options_.acquireThreshold >= 0 ? options_.acquireThreshold : sdm_.confidenceThreshold();
}

float FaceTracker::keepThreshold() const {
  return options_.keepThreshold >= 0 ? options_.keepThreshold : 0.6f * acquireThreshold();
}

// Rejects shapes that cannot be a visible face: degenerate, tiny, or centred outside the frame.
bool FaceTracker::plausible(const Shape68& shape, const GrayView& frame) const {
  float cx = 0, cy = 0;
  for (const Point2& p : shape.p) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
    cx += p.x;
    cy += p.y;
  }
  cx /= kNumLandmarks;
  cy /= kNumLandmarks;
  const float eye = std::hypot(shape.p[45].x - shape.p[36].x, shape.p[45].y - shape.p[36].y);
  return eye >= options_.minEyeDistance && cx >= 0 && cy >= 0 && cx < frame.width && cy < frame.height;
}

// One tracking step from the previous frame's landmarks (the pyramid already built): true when the
// face is still there; otherwise tracking stops (lost: re-detect on this very frame, not drift).
bool FaceTracker::trackPrevious(const GrayView& frame) {
  if (!tracking_) return false;
  Shape68 shape = fitter_.initialFromShape(previous_);
  const float conf = fitter_.fit(pyramid_, shape);
  if (conf >= keepThreshold() && plausible(shape, frame)) {
    finish(frame, shape, conf, TrackMode::Tracked);
    return true;
  }
  tracking_ = false;
  return false;
}

const FrameResult& FaceTracker::process(const GrayView& frame) {
  pyramid_.build(frame);
  if (!trackPrevious(frame) && !detectAndFit(frame)) result_ = FrameResult{};
  return result_;
}

// Fits every Haar detection (largest/strongest first) and keeps the first that passes the threshold.
bool FaceTracker::detectAndFit(const GrayView& frame) {
  detector_.detect(frame, options_.detect, boxes_);
  for (const FaceBox& fb : boxes_) {
    if (acquireFrom(frame, fitter_.initialFromBox(Box{fb.x, fb.y, fb.w, fb.h}, sdm_.detectorBoxPrior()))) return true;
  }
  return false;
}

// One acquisition start, the same for both detectors: a fit, then two more, each started from the
// last fit's similarity (as a tracked frame is), so a start box that is a little off converges in
// the second or third pass. Always both, not only below the threshold: a first fit can pass it while
// still off (mostly on dim, noisy frames), and on a photo there is no next frame to correct it
// (landmarks/val: mean NME 3.9 % -> 3.5 %). True (and tracking) when the last fit passes.
bool FaceTracker::acquireFrom(const GrayView& frame, Shape68 shape) {
  float conf = fitter_.fit(pyramid_, shape);
  for (int k = 0; k < kAcquireRefits; ++k) {
    shape = fitter_.initialFromShape(shape);
    conf = fitter_.fit(pyramid_, shape);
  }
  if (!(conf >= acquireThreshold() && plausible(shape, frame))) return false;
  finish(frame, shape, conf, TrackMode::Detected);
  return true;
}

const FrameResult& FaceTracker::fitBox(const GrayView& frame, const Box& box, bool detectorPrior) {
  pyramid_.build(frame);
  Shape68 shape = fitter_.initialFromBox(box, detectorPrior ? sdm_.detectorBoxPrior() : sdm_.gtBoxPrior());
  const float conf = fitter_.fit(pyramid_, shape);
  const bool keep = tracking_;
  finish(frame, shape, conf, TrackMode::Detected);
  result_.face = conf >= acquireThreshold();
  tracking_ = keep;
  return result_;
}

PixelRect FaceTracker::trackingRegion(int width, int height) const {
  const Point2 l = previous_.p[36], rt = previous_.p[45];
  const float margin = options_.trackingRegionMargin * std::hypot(rt.x - l.x, rt.y - l.y);
  const Box b = landmarkBox(previous_);
  auto clampTo = [](float v, int hi) { return !(v > 0) ? 0 : (v >= float(hi) ? hi : int(v)); };
  return PixelRect{clampTo(std::floor(b.x - margin), width), clampTo(std::floor(b.y - margin), height),
                   clampTo(std::ceil(b.x + b.w + margin) + 1, width), clampTo(std::ceil(b.y + b.h + margin) + 1, height)};
}

const FrameResult* FaceTracker::trackInRegion(const GrayView& frame, const PixelRect& region, bool lostIsFinal) {
  if (!tracking_) return nullptr;
  pyramid_.build(frame, region);
  Shape68 shape = fitter_.initialFromShape(previous_);
  const float conf = fitter_.fit(pyramid_, shape);
  if (fitter_.leftValid()) return nullptr;
  if (conf >= keepThreshold() && plausible(shape, frame)) {
    finish(frame, shape, conf, TrackMode::Tracked);
    return &result_;
  }
  if (!lostIsFinal) return nullptr;
  tracking_ = false;
  result_ = FrameResult{};
  return &result_;
}

const FrameResult& FaceTracker::track(const GrayView& frame) {
  pyramid_.build(frame);
  if (!trackPrevious(frame)) result_ = FrameResult{};
  return result_;
}

// The mean shape placed by the landmark-box prior in `box` (the face's upright 68-point box), then
// rolled by `roll` (radians) about the box centre.
Shape68 FaceTracker::initialFromRolledBox(const Box& box, float roll) const {
  Shape68 shape = fitter_.initialFromBox(box, sdm_.gtBoxPrior());
  if (!(std::fabs(roll) >= 0.02f)) return shape;  // ~1 deg, or NaN: upright
  const float c = std::cos(roll), s = std::sin(roll), cx = box.x + box.w * 0.5f, cy = box.y + box.h * 0.5f;
  for (Point2& q : shape.p) {
    const float dx = q.x - cx, dy = q.y - cy;
    q.x = cx + c * dx - s * dy;
    q.y = cy + s * dx + c * dy;
  }
  return shape;
}

const FrameResult& FaceTracker::acquire(const GrayView& frame, const Box* boxes, const float* rolls, int count) {
  pyramid_.build(frame);
  tracking_ = false;
  for (int i = 0; i < count; ++i) {
    if (acquireFrom(frame, initialFromRolledBox(boxes[i], rolls ? rolls[i] : 0.0f))) return result_;
  }
  result_ = FrameResult{};
  return result_;
}

void FaceTracker::finish(const GrayView& frame, const Shape68& shape, float confidence, TrackMode mode) {
  result_.face = true;
  result_.mode = mode;
  result_.confidence = confidence;
  result_.landmarks = shape;
  result_.box = landmarkBox(shape);
  previous_ = shape;
  tracking_ = true;
  solvePose(frame);
}

void FaceTracker::solvePose(const GrayView& frame) {
  for (int i = 0; i < kNumLandmarks; ++i) {
    image2d_[2 * i] = result_.landmarks.p[i].x;
    image2d_[2 * i + 1] = result_.landmarks.p[i].y;
  }
  const CameraIntrinsics k = haveIntrinsics_ ? intrinsics_ : intrinsicsFromImageSize(frame.width, frame.height);
  PoseCV cv{};
  if (solveEpnp(object3d_, image2d_, kNumLandmarks, k, cv))
    result_.pose = toThreeConvention(cv);
  else
    result_.pose = HeadPose{};
}

}  // namespace aumotion
