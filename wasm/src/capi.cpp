// The C ABI of the core, exported to JavaScript (emscripten) and to native tools.
// Every entry point validates its arguments and reports errors as codes plus a message, so a bad
// call from JS can never corrupt memory or abort the module.
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>
#include "face_crop.hpp"
#include "face_tracker.hpp"

using namespace aumotion;

namespace {

constexpr int kMaxSide = 8192;  // 8K frames; anything larger is rejected, not allocated

// Result layout shared with web/src/faceTracker.js (RESULT_* offsets there).
enum : int {
  kResFace = 0, kResMode = 1, kResConfidence = 2, kResBox = 3, kResLandmarks = 7,
  kResQuaternion = 7 + 136, kResYawPitchRoll = kResQuaternion + 4, kResTranslation = kResYawPitchRoll + 3,
  kResReproj = kResTranslation + 3, kResPoseOk = kResReproj + 1, kResSize = kResPoseOk + 1
};

enum : int { kOk = 0, kErrArgs = -1, kErrModel = -2, kErrNotReady = -3, kErrSize = -4 };

struct Handle {
  FaceTracker tracker;
  std::vector<uint8_t> frame;  // RGBA or gray input written by the caller, reused across frames
  GrayImage gray;
  float result[kResSize] = {};
  std::vector<uint8_t> crop;   // last aligned face crop, RGB
  std::string error;
};

void writeResult(Handle& h, const FrameResult& r) {
  float* o = h.result;
  std::memset(o, 0, sizeof(h.result));
  o[kResFace] = r.face ? 1.f : 0.f;
  o[kResMode] = float(int(r.mode));
  o[kResConfidence] = r.confidence;
  if (r.mode == TrackMode::None) return;  // fitBox reports its fit even when rejected (face = 0)
  o[kResBox] = r.box.x; o[kResBox + 1] = r.box.y; o[kResBox + 2] = r.box.w; o[kResBox + 3] = r.box.h;
  std::memcpy(o + kResLandmarks, r.landmarks.p, sizeof(r.landmarks.p));
  std::memcpy(o + kResQuaternion, r.pose.quaternion, 4 * sizeof(float));
  std::memcpy(o + kResYawPitchRoll, r.pose.yawPitchRoll, 3 * sizeof(float));
  std::memcpy(o + kResTranslation, r.pose.translation, 3 * sizeof(float));
  o[kResReproj] = r.pose.reprojRms;
  o[kResPoseOk] = r.pose.ok ? 1.f : 0.f;
}

using ModelLoader = bool (FaceTracker::*)(const uint8_t*, size_t, std::string*);

int loadModel(void* p, const uint8_t* bytes, int size, const char* what, ModelLoader load) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return kErrArgs;
  if (!bytes || size <= 0) {
    h->error = std::string(what) + ": the file is empty";
    return kErrModel;
  }
  return (h->tracker.*load)(bytes, size_t(size), &h->error) ? kOk : kErrModel;
}

bool validSize(int w, int h) { return w > 0 && h > 0 && w <= kMaxSide && h <= kMaxSide; }

// Gray view of the frame buffer (converting RGBA in place into the reused gray image).
bool frameView(Handle& h, int w, int hgt, int channels, GrayView& view) {
  if (!validSize(w, hgt) || (channels != 1 && channels != 4)) return false;
  if (h.frame.size() < size_t(w) * size_t(hgt) * size_t(channels)) return false;
  if (channels == 1) {
    view = GrayView{h.frame.data(), w, hgt, w};
  } else {
    rgbaToGray(h.frame.data(), w, hgt, h.gray);
    view = h.gray.view();
  }
  return true;
}

}  // namespace

extern "C" {

int au_result_size() { return kResSize; }

void* au_tracker_create() { return new (std::nothrow) Handle(); }
void au_tracker_destroy(void* p) { delete static_cast<Handle*>(p); }

const char* au_tracker_error(void* p) { return p ? static_cast<Handle*>(p)->error.c_str() : "null tracker"; }

// Loading copies nothing the caller must keep: `bytes` may be freed afterwards.
int au_tracker_load_sdm(void* p, const uint8_t* bytes, int size) {
  return loadModel(p, bytes, size, "SDM model", &FaceTracker::loadSdm);
}

int au_tracker_load_detector(void* p, const uint8_t* bytes, int size) {
  return loadModel(p, bytes, size, "face detector", &FaceTracker::loadDetector);
}

// A buffer for one frame of `channels` (1 = gray, 4 = RGBA) bytes per pixel, owned by the
// tracker and reused: JS writes pixels straight into WASM memory, nothing is allocated per frame.
uint8_t* au_tracker_frame_buffer(void* p, int w, int hgt, int channels) {
  auto* h = static_cast<Handle*>(p);
  if (!h || !validSize(w, hgt) || (channels != 1 && channels != 4)) return nullptr;
  const size_t need = size_t(w) * size_t(hgt) * size_t(channels);
  if (h->frame.size() < need) h->frame.resize(need);
  return h->frame.data();
}

const float* au_tracker_result(void* p) { return p ? static_cast<Handle*>(p)->result : nullptr; }

int au_tracker_process(void* p, int w, int hgt, int channels) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return kErrArgs;
  if (!h->tracker.ready()) {
    h->error = "tracker models are not loaded";
    return kErrNotReady;
  }
  GrayView view;
  if (!frameView(*h, w, hgt, channels, view)) {
    h->error = "frame size does not match the frame buffer (or is 0 or over 8192 px)";
    return kErrSize;
  }
  writeResult(*h, h->tracker.process(view));
  return h->result[kResFace] > 0 ? 1 : 0;
}

// Fits from a caller-supplied box; prior 0 = landmark bounding box, 1 = detector box.
int au_tracker_fit_box(void* p, int w, int hgt, int channels, float bx, float by, float bw, float bh, int prior) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return kErrArgs;
  if (!h->tracker.ready()) return kErrNotReady;
  GrayView view;
  if (!frameView(*h, w, hgt, channels, view)) return kErrSize;
  // A face box must be finite, at least 4 px, at most 4x the frame, and centred near the frame:
  // anything else cannot hold a face and would push the fit far outside float precision.
  const float side = float(w > hgt ? w : hgt), cx = bx + bw / 2, cy = by + bh / 2;
  if (!std::isfinite(bx) || !std::isfinite(by) || !std::isfinite(bw) || !std::isfinite(bh) || bw < 4 || bh < 4 ||
      bw > 4 * side || bh > 4 * side || cx < -float(w) || cx > 2.0f * w || cy < -float(hgt) || cy > 2.0f * hgt) {
    h->error = "box must be finite, 4 px to 4x the frame in size, and centred near the frame";
    return kErrArgs;
  }
  writeResult(*h, h->tracker.fitBox(view, Box{bx, by, bw, bh}, prior != 0));
  return h->result[kResFace] > 0 ? 1 : 0;
}

void au_tracker_reset(void* p) {
  if (p) static_cast<Handle*>(p)->tracker.reset();
}

// Options: 0 acquire threshold, 1 keep threshold, 2 min eye distance px, 3 detector max input side,
// 4 detector min neighbours, 5 detector scale factor. Returns 0, or -1 for an unknown key/bad value.
int au_tracker_set_option(void* p, int key, float value) {
  auto* h = static_cast<Handle*>(p);
  if (!h || !std::isfinite(value)) return kErrArgs;
  TrackerOptions& o = h->tracker.options();
  switch (key) {
    case 0: o.acquireThreshold = value; break;
    case 1: o.keepThreshold = value; break;
    case 2: o.minEyeDistance = value; break;
    case 3: o.detect.maxInputSide = value; break;
    case 4: if (value < 0 || value > 50) return kErrArgs; o.detect.minNeighbors = int(value); break;
    case 5: if (value <= 1.0f || value > 2.0f) return kErrArgs; o.detect.scaleFactor = value; break;
    default: return kErrArgs;
  }
  return kOk;
}

// Intrinsics in pixels; fx <= 0 goes back to the default from the image size.
void au_tracker_set_intrinsics(void* p, float fx, float fy, float cx, float cy) {
  auto* h = static_cast<Handle*>(p);
  if (!h || !(fx > 0) || !(fy > 0) || !std::isfinite(cx) || !std::isfinite(cy)) return;
  h->tracker.setIntrinsics(CameraIntrinsics{fx, fy, cx, cy});
}

// Stand-alone EPnP against the mean face: points = 68 x 2 pixels; out = quaternion(4), yaw/pitch/
// roll(3), translation(3), reprojection rms(1). Returns 0 or an error code.
int au_solve_pose(const float* points, int w, int hgt, float* out) {
  if (!points || !out || !validSize(w, hgt)) return kErrArgs;
  double obj[kNumLandmarks * 3], img[kNumLandmarks * 2];
  for (int i = 0; i < kNumLandmarks * 3; ++i) obj[i] = kMeanFace3d[i];
  for (int i = 0; i < kNumLandmarks * 2; ++i) img[i] = points[i];
  PoseCV cv{};
  if (!solveEpnp(obj, img, kNumLandmarks, intrinsicsFromImageSize(w, hgt), cv)) return kErrArgs;
  const HeadPose hp = toThreeConvention(cv);
  std::memcpy(out, hp.quaternion, 4 * sizeof(float));
  std::memcpy(out + 4, hp.yawPitchRoll, 3 * sizeof(float));
  std::memcpy(out + 7, hp.translation, 3 * sizeof(float));
  out[10] = hp.reprojRms;
  return kOk;
}

// Aligned RGB face crop (size x size x 3) of the current frame buffer from the last result's
// landmarks (the AU regressor's input). Returns a pointer into the tracker, or null.
uint8_t* au_tracker_crop(void* p, int w, int hgt, int channels, int size) {
  auto* h = static_cast<Handle*>(p);
  if (!h || !h->tracker.result().face || !validSize(w, hgt) || size < kCropMinSize || size > kCropMaxSize) return nullptr;
  if (h->frame.size() < size_t(w) * size_t(hgt) * size_t(channels)) return nullptr;
  h->crop.resize(size_t(size) * size * 3);
  const Shape68& lm = h->tracker.result().landmarks;
  return cropFace(h->frame.data(), w, hgt, channels, lm, size, h->crop.data()) ? h->crop.data() : nullptr;
}

const float* au_mean_face3d() { return kMeanFace3d; }

}  // extern "C"
