#include "sdm_model.hpp"

#include <cmath>
#include <cstring>
#include "byte_reader.hpp"

namespace aumotion {

namespace {
constexpr char kMagic[4] = {'A', 'U', 'S', 'D'};
constexpr uint32_t kVersion = 1;

bool finite(const float* v, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
}  // namespace

bool SdmModel::load(const uint8_t* bytes, size_t size, std::string* error) {
  stages_.clear();
  if (!checkModelEnvelope(bytes, size, kMagic, kVersion, "SDM model", error)) return false;
  if (!parse(bytes, size, error)) {
    stages_.clear();
    return false;
  }
  return true;
}

bool SdmModel::parse(const uint8_t* bytes, size_t size, std::string* error) {
  auto fail = [&](const char* msg) {
    if (error) *error = std::string("SDM model: ") + msg;
    return false;
  };
  ByteReader r(bytes + 8, size - 12);
  const uint32_t nPoints = r.u32(), nStages = r.u32(), hogDims = r.u32();
  if (!r.ok() || nPoints != kNumLandmarks || hogDims != kHogDims)
    return fail("landmark count or feature layout does not match this build");
  if (nStages < 1 || nStages > 16) return fail("stage count out of range");
  r.read(mean_.p, sizeof(mean_.p));
  r.read(boxPrior_, sizeof(boxPrior_));
  stages_.resize(nStages);
  for (Stage& s : stages_) {
    s.patchSize = r.f32();
    const uint32_t k = r.u32();
    if (!r.ok() || k < 1 || k > 256 || !(s.patchSize > 0 && s.patchSize < 4)) return fail("corrupt stage header");
    s.rank = int(k);
    s.basis.resize(size_t(2 * kNumLandmarks) * k);
    std::vector<float> offset(k), rowScale(k);
    r.read(s.basis.data(), s.basis.size() * 4);
    r.read(offset.data(), k * 4);
    r.read(rowScale.data(), k * 4);
    const int8_t* q = reinterpret_cast<const int8_t*>(r.skip(size_t(k) * kFeatureDims));
    if (!r.ok()) return fail("file truncated inside a stage");
    if (!finite(s.basis.data(), s.basis.size()) || !finite(offset.data(), k) || !finite(rowScale.data(), k))
      return fail("non-finite stage parameters");
    s.regression.assign(q, rowScale.data(), offset.data(), int(k), kFeatureDims);
  }
  confBias_ = r.f32();
  plattA_ = r.f32();
  plattB_ = r.f32();
  confThreshold_ = r.f32();
  confW_.resize(kFeatureDims);
  r.read(confW_.data(), confW_.size() * 4);
  if (!r.ok()) return fail("file truncated in the confidence model");
  if (r.remaining() != 0) return fail("trailing bytes after the confidence model");
  if (!finite(&mean_.p[0].x, 2 * kNumLandmarks) || !finite(confW_.data(), confW_.size()))
    return fail("non-finite parameters");
  return true;
}

float SdmModel::confidence(const float* features) const {
  float s = confBias_;
  for (int j = 0; j < kFeatureDims; ++j) s += confW_[j] * features[j];
  return 1.0f / (1.0f + std::exp(-(plattA_ * s + plattB_)));
}

Shape68 SdmFitter::initialFromBox(const Box& box, const BoxPrior& prior) const {
  Similarity s;
  s.a = prior.scale * box.w;
  s.b = 0;
  s.tx = box.x + box.w * (0.5f + prior.dx);
  s.ty = box.y + box.w * prior.dy + box.h * 0.5f;
  Shape68 out;
  for (int i = 0; i < kNumLandmarks; ++i) out.p[i] = s.apply(model_.meanShape().p[i]);
  return out;
}

Shape68 SdmFitter::initialFromShape(const Shape68& previous) const {
  const Similarity s = frameOf(previous);
  Shape68 out;
  for (int i = 0; i < kNumLandmarks; ++i) out.p[i] = s.apply(model_.meanShape().p[i]);
  return out;
}

void SdmFitter::applyStage(const SdmModel::Stage& stage, const GrayPyramid& pyr, Shape68& shape) {
  const Similarity frame = frameOf(shape);
  hog_.extract(pyr, shape.p, kNumLandmarks, frame, stage.patchSize, features_.data());
  const int k = stage.rank;
  stage.regression.apply(features_.data(), coeffs_.data(), scratch_);
  for (int i = 0; i < kNumLandmarks; ++i) {
    Point2 d{0, 0};
    const float* bx = stage.basis.data() + size_t(2 * i) * k;
    const float* by = bx + k;
    for (int r = 0; r < k; ++r) {
      d.x += bx[r] * coeffs_[r];
      d.y += by[r] * coeffs_[r];
    }
    const Point2 di = frame.applyLinear(d);
    shape.p[i].x += di.x;
    shape.p[i].y += di.y;
  }
}

float SdmFitter::fit(const GrayPyramid& pyr, Shape68& shape) {
  const auto& stages = model_.stages();
  hog_.clearLeftValid();
  for (size_t s = 0; s < stages.size(); ++s) applyStage(stages[s], pyr, shape);
  // Confidence reads the features the last stage just computed (finest patches, at the shape
  // before its small final update): no extra HOG pass. The head is trained on exactly these.
  return model_.confidence(features_.data());
}

}  // namespace aumotion
