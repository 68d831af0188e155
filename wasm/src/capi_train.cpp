// C entry points used by the training scripts (native build, through ctypes). They expose the very
// functions the runtime uses, so training sees the same features and the same cascade.
#include <cstring>
#include <memory>
#include <string>
#include "face_detector.hpp"
#include "sdm_model.hpp"

using namespace aumotion;

namespace {
struct TrainContext {
  GrayPyramid pyramid;
  HogExtractor hog;
};
TrainContext& ctx() {
  static TrainContext c;
  return c;
}
std::string& lastError() {
  static std::string e;
  return e;
}
// A model file (SdmModel, FaceDetector) loaded and checked, or null with the reason in lastError().
template <class Model>
void* loadOrNull(const uint8_t* bytes, int size) {
  auto* m = new Model();
  if (!m->load(bytes, size_t(size < 0 ? 0 : size), &lastError())) {
    delete m;
    return nullptr;
  }
  return m;
}
}  // namespace

extern "C" {

const char* au_train_last_error() { return lastError().c_str(); }

// HOG features of `shape` (2*68 floats, pixels) in the frame of `frame` = (a, b, tx, ty).
int au_train_features(const uint8_t* gray, int width, int height, const float* shape, const float* frame,
                      float patchSize, float* out) {
  if (!gray || width < 8 || height < 8 || !shape || !frame || !out || !(patchSize > 0)) return -1;
  GrayView view{gray, width, height, width};
  ctx().pyramid.build(view);
  Similarity s{frame[0], frame[1], frame[2], frame[3]};
  ctx().hog.extract(ctx().pyramid, reinterpret_cast<const Point2*>(shape), kNumLandmarks, s, patchSize, out);
  return 0;
}

void* au_train_model_load(const uint8_t* bytes, int size) { return loadOrNull<SdmModel>(bytes, size); }

void au_train_model_free(void* model) { delete static_cast<SdmModel*>(model); }

// Runs the whole cascade from `shape` (in/out); returns the confidence.
float au_train_model_fit(void* model, const uint8_t* gray, int width, int height, float* shape) {
  static thread_local std::unique_ptr<SdmFitter> fitter;
  static thread_local const SdmModel* fitterModel = nullptr;
  auto* m = static_cast<SdmModel*>(model);
  if (!m || !gray || !shape) return -1;
  if (fitterModel != m) {
    fitter.reset(new SdmFitter(*m));
    fitterModel = m;
  }
  GrayView view{gray, width, height, width};
  ctx().pyramid.build(view);
  Shape68 s;
  std::memcpy(static_cast<void*>(s.p), shape, sizeof(s.p));
  const float conf = fitter->fit(ctx().pyramid, s);
  std::memcpy(shape, s.p, sizeof(s.p));
  return conf;
}

void* au_train_detector_load(const uint8_t* bytes, int size) { return loadOrNull<FaceDetector>(bytes, size); }

// Detections as rows of (x, y, w, h, score); returns how many were written (at most `max`).
int au_train_detect(void* detector, const uint8_t* gray, int width, int height, float* out, int max) {
  static thread_local std::vector<FaceBox> boxes;
  auto* d = static_cast<FaceDetector*>(detector);
  if (!d || !gray || !out || width < 8 || height < 8) return -1;
  d->detect(GrayView{gray, width, height, width}, DetectOptions{}, boxes);
  int n = 0;
  for (const FaceBox& b : boxes) {
    if (n == max) break;
    float* o = out + 5 * n++;
    o[0] = b.x; o[1] = b.y; o[2] = b.w; o[3] = b.h; o[4] = b.score;
  }
  return n;
}

}  // extern "C"

#include "face_crop.hpp"

extern "C" {

// Aligned face crop (size x size x 3 RGB) of an RGBA frame from 68 landmarks (2*68 floats).
int au_train_crop(const uint8_t* rgba, int width, int height, const float* landmarks, int size, uint8_t* out) {
  if (!landmarks) return -1;
  Shape68 s;
  std::memcpy(static_cast<void*>(s.p), landmarks, sizeof(s.p));
  return cropFace(rgba, width, height, 4, s, size, out) ? 0 : -1;
}

}  // extern "C"
