#include "face_detector.hpp"

#include "byte_reader.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>

namespace aumotion {

namespace {

// ---------------------------------------------------------------------------------------------
// Model file helpers

constexpr char kMagic[4] = {'A', 'U', 'H', 'C'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeaderBytes = 28;  // magic + version + winW + winH + nStages + nClassifiers + nRects
constexpr uint32_t kMaxStages = 1000, kMaxClassifiers = 100000, kMaxRectsPerFeature = 3;
// OpenCV lowers every stage threshold by this when it reads a cascade (cascadedetect.cpp,
// THRESHOLD_EPS), so windows whose stage sum equals the threshold pass.
constexpr float kStageThresholdEps = 1e-5f;

// Sequential little-endian reads. load() checks the exact file size before any of these run,
// so they cannot overrun; memcpy keeps unaligned reads legal. (WASM and x86 are little-endian.)
struct Cursor {
  const uint8_t* p;
  uint32_t u32() {
    uint32_t v;
    std::memcpy(&v, p, 4);
    p += 4;
    return v;
  }
  float f32() {
    float v;
    std::memcpy(&v, p, 4);
    p += 4;
    return v;
  }
  uint8_t u8() { return *p++; }
};

bool fail(std::string* error, const std::string& why) {
  if (error) *error = "face detector model: " + why;
  return false;
}

// ---------------------------------------------------------------------------------------------
// Image resampling and integral images

double roundHalfUp(double v) { return std::floor(v + 0.5); }

// Source taps of one output position for an area-average downscale, as OpenCV's
// computeResizeAreaTab builds them: every source cell overlapping [d*scale, (d+1)*scale) with its
// overlap as a fraction of the cell. Calls add(srcIndex, weight).
template <class Add>
void areaTaps(int d, double scale, int srcSize, Add add) {
  const double f1 = d * scale, f2 = f1 + scale;
  const double cell = std::min(scale, srcSize - f1);
  int s1 = int(std::ceil(f1)), s2 = int(std::floor(f2));
  s2 = std::min(s2, srcSize - 1);
  s1 = std::min(s1, s2);
  if (s1 - f1 > 1e-3) add(s1 - 1, float((s1 - f1) / cell));
  for (int s = s1; s < s2; ++s) add(s, float(1.0 / cell));
  if (f2 - s2 > 1e-3) add(s2, float(std::min(std::min(f2 - s2, 1.), cell) / cell));
}

inline uint8_t saturateRound(float v) { return uint8_t(std::min(255L, std::max(0L, std::lrintf(v)))); }

// Area-average downscale, a reimplementation of cv::resize INTER_AREA for 8-bit images: every
// output pixel is the mean of the input area it covers, so the first reduction does not alias,
// and OpenCV fed the same input sees the same working image. `tapSrc`, `tapDst`, `tapW` and
// `rows` are scratch buffers kept by the caller.
void resizeArea(const GrayView& src, int dw, int dh, GrayImage& dst, std::vector<int>& tapSrc,
                std::vector<int>& tapDst, std::vector<float>& tapW, std::vector<float>& rows) {
  dst.resize(dw, dh);
  const double scaleX = 1.0 / (double(dw) / src.width), scaleY = 1.0 / (double(dh) / src.height);
  const int iX = int(std::lrint(scaleX)), iY = int(std::lrint(scaleY));
  if (std::abs(scaleX - iX) < DBL_EPSILON && std::abs(scaleY - iY) < DBL_EPSILON) {
    // Integer ratio: OpenCV's fast path, a plain block mean; its 2x2 SIMD kernel rounds half up.
    const float inv = 1.f / float(iX * iY);
    for (int dy = 0; dy < dh; ++dy) {
      uint8_t* out = dst.data() + size_t(dy) * dw;
      for (int dx = 0; dx < dw; ++dx) {
        int sum = 0;
        for (int y = dy * iY; y < (dy + 1) * iY; ++y)
          for (int x = dx * iX; x < (dx + 1) * iX; ++x) sum += src.data[size_t(y) * src.stride + x];
        out[dx] = iX * iY == 4 ? uint8_t((sum + 2) >> 2) : saturateRound(float(sum) * inv);
      }
    }
    return;
  }
  tapSrc.clear();
  tapDst.clear();
  tapW.clear();
  for (int dx = 0; dx < dw; ++dx)
    areaTaps(dx, scaleX, src.width, [&](int s, float w) {
      tapSrc.push_back(s);
      tapDst.push_back(dx);
      tapW.push_back(w);
    });
  rows.resize(2 * size_t(dw));
  float* buf = rows.data();
  float* acc = buf + dw;
  for (int dy = 0; dy < dh; ++dy) {
    std::fill(acc, acc + dw, 0.f);
    // Horizontal pass per source row, then the row weight, in OpenCV's order (float rounding).
    areaTaps(dy, scaleY, src.height, [&](int sy, float beta) {
      const uint8_t* row = src.data + size_t(sy) * src.stride;
      std::fill(buf, buf + dw, 0.f);
      for (size_t k = 0; k < tapSrc.size(); ++k) buf[tapDst[k]] += row[tapSrc[k]] * tapW[k];
      for (int dx = 0; dx < dw; ++dx) acc[dx] += beta * buf[dx];
    });
    uint8_t* out = dst.data() + size_t(dy) * dw;
    for (int dx = 0; dx < dw; ++dx) out[dx] = saturateRound(acc[dx]);
  }
}

// One bilinear tap as cv::resize INTER_LINEAR_EXACT computes it: source position
// (d + 0.5) * scale - 0.5, weight of the right/lower neighbour in 8-bit fixed point, border
// positions clamped to the edge pixel with weight 1.
void linearTap(int d, double scale, int srcSize, int& ofs, int& w1) {
  const double f = scale * (d + 0.5) - 0.5;
  const int i = int(std::floor(f));
  ofs = 0;
  w1 = 0;
  if (i < 0 || srcSize < 2) return;
  if (i >= srcSize - 1) {
    ofs = srcSize - 1;
    return;
  }
  ofs = i;
  w1 = int(std::nearbyint((f - i) * 256.0));
}

// Bit-exact reimplementation of OpenCV's 8-bit INTER_LINEAR_EXACT resize, which is how
// CascadeClassifier builds its pyramid; matching it keeps our raw detections identical to OpenCV's.
void resizeBilinear(const GrayView& src, int dw, int dh, GrayImage& dst, std::vector<int>& xOfs,
                    std::vector<int>& xCoef) {
  dst.resize(dw, dh);
  xOfs.resize(size_t(dw));
  xCoef.resize(size_t(dw));
  const double scaleX = 1.0 / (double(dw) / src.width), scaleY = 1.0 / (double(dh) / src.height);
  for (int dx = 0; dx < dw; ++dx) linearTap(dx, scaleX, src.width, xOfs[dx], xCoef[dx]);
  for (int dy = 0; dy < dh; ++dy) {
    int y0, wy1;
    linearTap(dy, scaleY, src.height, y0, wy1);
    const uint8_t* r0 = src.data + size_t(y0) * src.stride;
    const uint8_t* r1 = y0 + 1 < src.height ? r0 + src.stride : r0;
    uint8_t* out = dst.data() + size_t(dy) * dw;
    for (int dx = 0; dx < dw; ++dx) {
      const int x0 = xOfs[dx], x1 = x0 + 1 < src.width ? x0 + 1 : x0, wx1 = xCoef[dx];
      const uint32_t h0 = uint32_t(r0[x0] * (256 - wx1) + r0[x1] * wx1);
      const uint32_t h1 = uint32_t(r1[x0] * (256 - wx1) + r1[x1] * wx1);
      out[dx] = uint8_t((h0 * uint32_t(256 - wy1) + h1 * uint32_t(wy1) + 32768u) >> 16);
    }
  }
}

// Integral and squared-integral images with a zero first row/column, `stride` entries per row.
// Unsigned arithmetic wraps modulo 2^32; window sums (differences of four corners) are still exact
// because every window's true sum is far below 2^32 — the same trick OpenCV's 32-bit buffers use.
void integral(const GrayView& img, int stride, uint32_t* sum, uint32_t* sq) {
  std::fill(sum, sum + img.width + 1, 0u);
  std::fill(sq, sq + img.width + 1, 0u);
  for (int y = 0; y < img.height; ++y) {
    const uint8_t* row = img.data + size_t(y) * img.stride;
    const uint32_t* sPrev = sum + size_t(y) * stride;
    const uint32_t* qPrev = sq + size_t(y) * stride;
    uint32_t* s = sum + size_t(y + 1) * stride;
    uint32_t* q = sq + size_t(y + 1) * stride;
    uint32_t rs = 0, rq = 0;
    s[0] = q[0] = 0;
    for (int x = 0; x < img.width; ++x) {
      rs += row[x];
      rq += uint32_t(row[x]) * row[x];
      s[x + 1] = sPrev[x + 1] + rs;
      q[x + 1] = qPrev[x + 1] + rq;
    }
  }
}

inline uint32_t boxSum(const uint32_t* p, const int* ofs) { return p[ofs[0]] - p[ofs[1]] - p[ofs[2]] + p[ofs[3]]; }

void cornerOffsets(int x, int y, int w, int h, int stride, int* ofs) {
  ofs[0] = y * stride + x;
  ofs[1] = y * stride + x + w;
  ofs[2] = (y + h) * stride + x;
  ofs[3] = (y + h) * stride + x + w;
}

// ---------------------------------------------------------------------------------------------
// Grouping (cv::groupRectangles semantics)

// OpenCV's SimilarRects: all four edges within eps * mean(min width, min height).
template <class Box>
bool similar(const Box& a, const Box& b, double eps) {
  const double delta = eps * (std::min(a.w, b.w) + std::min(a.h, b.h)) * 0.5;
  return std::abs(a.x - b.x) <= delta && std::abs(a.y - b.y) <= delta &&
         std::abs(a.x + a.w - b.x - b.w) <= delta && std::abs(a.y + a.h - b.y - b.h) <= delta;
}

int findRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

// True when `inner` lies inside `outer` (widened by eps) and `outer` is the better-supported box;
// OpenCV drops such boxes as duplicates of a face found at a larger scale.
template <class Box>
bool swallowed(const Box& inner, int nInner, const Box& outer, int nOuter, double eps) {
  const int dx = int(std::lrint(outer.w * eps)), dy = int(std::lrint(outer.h * eps));
  return inner.x >= outer.x - dx && inner.y >= outer.y - dy && inner.x + inner.w <= outer.x + outer.w + dx &&
         inner.y + inner.h <= outer.y + outer.h + dy && (nOuter > std::max(3, nInner) || nInner < 3);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Loading

bool FaceDetector::load(const uint8_t* bytes, size_t size, std::string* error) {
  stages_.clear();
  stumps_.clear();
  rects_.clear();
  fast_.clear();
  stride_ = 0;
  if (parse(bytes, size, error)) return true;
  stages_.clear();
  stumps_.clear();
  rects_.clear();
  return false;
}

bool FaceDetector::parse(const uint8_t* bytes, size_t size, std::string* error) {
  if (!bytes || size < kHeaderBytes + 4) return fail(error, "truncated (" + std::to_string(size) + " bytes)");
  if (std::memcmp(bytes, kMagic, 4) != 0) return fail(error, "bad magic (not an AUHC file)");
  Cursor c{bytes + 4};
  const uint32_t version = c.u32();
  if (version != kVersion) return fail(error, "unsupported version " + std::to_string(version));
  const uint32_t winW = c.u32(), winH = c.u32(), nStages = c.u32(), nCls = c.u32(), nRects = c.u32();
  // The 1-pixel-inset variance window needs at least 3x3; coordinates are stored as u8.
  if (winW < 3 || winH < 3 || winW > 255 || winH > 255) return fail(error, "bad window size");
  if (nStages < 1 || nStages > kMaxStages) return fail(error, "bad stage count " + std::to_string(nStages));
  if (nCls < nStages || nCls > kMaxClassifiers) return fail(error, "bad classifier count " + std::to_string(nCls));
  if (nRects < nCls || nRects > uint64_t(nCls) * kMaxRectsPerFeature) return fail(error, "bad rectangle count");
  const uint64_t expected = kHeaderBytes + 8ull * nStages + 16ull * nCls + 8ull * nRects + 4;
  if (size != expected)
    return fail(error, (size < expected ? "truncated: " : "trailing bytes: ") + std::to_string(size) +
                           " bytes, expected " + std::to_string(expected));
  uint32_t stored;
  std::memcpy(&stored, bytes + size - 4, 4);
  if (crc32(bytes, size - 4) != stored) return fail(error, "checksum mismatch (corrupt file)");

  stages_.resize(nStages);
  uint64_t total = 0;
  for (auto& s : stages_) {
    const uint32_t n = c.u32();
    if (n < 1 || n > nCls) return fail(error, "bad stage size");
    s.count = int(n);
    total += n;
  }
  if (total != nCls) return fail(error, "stage sizes do not add up to the classifier count");
  for (auto& s : stages_) s.threshold = c.f32() - kStageThresholdEps;

  stumps_.resize(nCls);
  total = 0;
  for (auto& s : stumps_) {
    const uint32_t n = c.u32();
    if (n < 1 || n > kMaxRectsPerFeature) return fail(error, "bad feature rectangle count");
    s.firstRect = int(total);
    s.rectCount = int(n);
    total += n;
  }
  if (total != nRects) return fail(error, "feature sizes do not add up to the rectangle count");
  for (auto& s : stumps_) s.threshold = c.f32();
  for (auto& s : stumps_) s.left = c.f32();
  for (auto& s : stumps_) s.right = c.f32();

  rects_.resize(nRects);
  for (auto& r : rects_) {
    r.x = c.u8();
    r.y = c.u8();
    r.w = c.u8();
    r.h = c.u8();
    if (r.w == 0 || r.h == 0 || r.x + r.w > int(winW) || r.y + r.h > int(winH))
      return fail(error, "empty feature rectangle or one outside the detection window");
  }
  for (auto& r : rects_) r.weight = c.f32();

  for (const auto& s : stages_)
    if (!std::isfinite(s.threshold)) return fail(error, "non-finite stage threshold");
  for (const auto& s : stumps_)
    if (!std::isfinite(s.threshold) || !std::isfinite(s.left) || !std::isfinite(s.right))
      return fail(error, "non-finite classifier value");
  for (const auto& r : rects_)
    if (!std::isfinite(r.weight)) return fail(error, "non-finite rectangle weight");
  winW_ = int(winW);
  winH_ = int(winH);
  intWeights_ = featureValuesAreExactInts();
  return true;
}

// OpenCV computes a feature as a float sum of weight * rectangle sum. When every weight is an
// integer and the largest possible |value| stays below 2^24, each float intermediate is an exact
// integer, so integer arithmetic gives bit-identical values without the int->float conversions.
// OpenCV's default face cascade only uses the weights -1, 2 and 3.
bool FaceDetector::featureValuesAreExactInts() const {
  const double maxRectSum = 255.0 * winW_ * winH_;
  for (const Stump& s : stumps_) {
    double bound = 0;
    for (int k = 0; k < s.rectCount; ++k) {
      const float w = rects_[size_t(s.firstRect + k)].weight;
      if (w != std::floor(w)) return false;
      bound += std::abs(double(w)) * maxRectSum;
    }
    if (bound >= 16777216.0) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Window evaluation

// Turns every stump's rectangles into offsets into an integral image with `stride` entries per
// row, so evaluating a feature is 12 loads. Rebuilt only when the working width changes.
void FaceDetector::compile(int stride) {
  stride_ = stride;
  cornerOffsets(1, 1, winW_ - 2, winH_ - 2, stride, normOfs_);
  fast_.resize(stumps_.size());
  for (size_t i = 0; i < stumps_.size(); ++i) {
    const Stump& s = stumps_[i];
    FastStump& f = fast_[i];
    for (int k = 0; k < 3; ++k) {
      const bool has = k < s.rectCount;
      const Rect r = has ? rects_[size_t(s.firstRect + k)] : Rect{0, 0, 0, 0, 0.f};
      cornerOffsets(r.x, r.y, r.w, r.h, stride, f.ofs[k]);
      f.weight[k] = r.weight;
      f.intWeight[k] = intWeights_ ? int(r.weight) : 0;
    }
    f.threshold = s.threshold;
    f.leaf[0] = s.left;
    f.leaf[1] = s.right;
  }
}

namespace {

// Unnormalised feature value with the float arithmetic and order of OpenCV's
// HaarEvaluator::OptFeature::operator(), or its exact integer equivalent. OpenCV skips the third
// rectangle when its weight is 0; a missing rectangle here has zero offsets (sum 0) and weight 0,
// so always adding it gives the same value without a hard-to-predict branch.
template <bool kIntWeights, class F>
inline float featureValue(const F& f, const uint32_t* sum) {
  if (kIntWeights) {
    return float(f.intWeight[0] * int(boxSum(sum, f.ofs[0])) + f.intWeight[1] * int(boxSum(sum, f.ofs[1])) +
                 f.intWeight[2] * int(boxSum(sum, f.ofs[2])));
  }
  const float v = f.weight[0] * float(int(boxSum(sum, f.ofs[0]))) + f.weight[1] * float(int(boxSum(sum, f.ofs[1])));
  return v + f.weight[2] * float(int(boxSum(sum, f.ofs[2])));
}

}  // namespace

// OpenCV's HaarEvaluator::setWindow + predictOrderedStump for one window whose top-left corner
// is at `sum`/`sq`. Returns -1 for a window rejected by its variance, -k for one rejected at stage
// k (so 0 means "failed the first stage", which lets the scan skip a position), 1 for a face.
template <bool kIntWeights>
int FaceDetector::evalWindow(const uint32_t* sum, const uint32_t* sq) const {
  // Normalise by the standard deviation over the window inset by one pixel, as OpenCV does:
  // nf = area * sqsum - sum^2 = area^2 * variance. Windows that are almost flat (std <= 10 grey
  // levels, i.e. area / sqrt(nf) >= 0.1) are rejected outright, exactly like OpenCV.
  const int valSum = int(boxSum(sum, normOfs_));
  const uint32_t valSq = boxSum(sq, normOfs_);
  const double area = double(winW_ - 2) * double(winH_ - 2);
  const double nf = area * valSq - double(valSum) * valSum;
  if (!(nf > 0.)) return -1;
  const float invNorm = float(1. / std::sqrt(nf));
  if (!(area * invNorm < 1e-1)) return -1;

  const FastStump* f = fast_.data();
  for (size_t si = 0; si < stages_.size(); ++si) {
    double stageSum = 0;
    for (int i = 0; i < stages_[si].count; ++i, ++f) {
      // Indexing the leaf pair instead of ?: keeps the compiler from emitting a branch on this
      // data-dependent (~50/50) comparison; mispredictions dominated the scan otherwise.
      stageSum += f->leaf[!(featureValue<kIntWeights>(*f, sum) * invNorm < f->threshold)];
    }
    if (stageSum < stages_[si].threshold) return -int(si);
  }
  return 1;
}

// Scans one pyramid level (already in sum_/sqsum_). `scale` maps level pixels to working-image
// pixels. Like OpenCV, a window that fails the very first stage also skips the next position.
void FaceDetector::scanLevel(int levelW, int levelH, float scale, int step) {
  const int boxW = int(std::lrintf(winW_ * scale)), boxH = int(std::lrintf(winH_ * scale));
  for (int y = 0; y + winH_ <= levelH; y += step) {
    const uint32_t* sRow = sum_.data() + size_t(y) * stride_;
    const uint32_t* qRow = sqsum_.data() + size_t(y) * stride_;
    for (int x = 0; x + winW_ <= levelW; x += step) {
      const int r = intWeights_ ? evalWindow<true>(sRow + x, qRow + x) : evalWindow<false>(sRow + x, qRow + x);
      if (r > 0) candidates_.push_back({int(std::lrintf(x * scale)), int(std::lrintf(y * scale)), boxW, boxH});
      if (r == 0) x += step;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Grouping

// cv::groupRectangles: partition raw hits into classes of mutually similar boxes (transitively),
// average each class, keep classes with more than minNeighbors members, and drop boxes that sit
// inside a better-supported one. Results go to groups_ with their member counts in counts_.
void FaceDetector::groupCandidates(int minNeighbors, double eps) {
  groups_.clear();
  counts_.clear();
  const int n = int(candidates_.size());
  if (minNeighbors <= 0) {  // OpenCV returns the raw hits untouched in this case
    groups_ = candidates_;
    counts_.assign(size_t(n), 1);
    return;
  }
  const IRect* c = candidates_.data();
  parent_.resize(size_t(n));
  for (int i = 0; i < n; ++i) parent_[i] = i;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (similar(c[i], c[j], eps)) parent_[findRoot(parent_, i)] = findRoot(parent_, j);

  // Label classes in order of first appearance and accumulate their integer sums.
  labels_.assign(size_t(n), -1);
  std::vector<IRect>& sums = groups_;
  for (int i = 0; i < n; ++i) {
    int& label = labels_[findRoot(parent_, i)];
    if (label < 0) {
      label = int(sums.size());
      sums.push_back({0, 0, 0, 0});
      counts_.push_back(0);
    }
    IRect& s = sums[size_t(label)];
    s.x += c[i].x, s.y += c[i].y, s.w += c[i].w, s.h += c[i].h;
    ++counts_[size_t(label)];
  }
  for (size_t k = 0; k < sums.size(); ++k) {  // mean, rounded like OpenCV (float 1/n, cvRound)
    const float inv = 1.f / counts_[k];
    IRect& s = sums[k];
    s = {int(std::lrintf(s.x * inv)), int(std::lrintf(s.y * inv)), int(std::lrintf(s.w * inv)), int(std::lrintf(s.h * inv))};
  }

  // Filter into candidates_ (reused as scratch), then move back.
  candidates_.clear();
  labels_.clear();
  const IRect* g = groups_.data();
  for (size_t i = 0; i < groups_.size(); ++i) {
    if (counts_[i] <= minNeighbors) continue;
    bool keep = true;
    for (size_t j = 0; j < groups_.size() && keep; ++j)
      if (j != i && counts_[j] > minNeighbors && swallowed(g[i], counts_[i], g[j], counts_[j], eps)) keep = false;
    if (keep) {
      candidates_.push_back(groups_[i]);
      labels_.push_back(counts_[i]);
    }
  }
  groups_.swap(candidates_);
  counts_.swap(labels_);
}

// ---------------------------------------------------------------------------------------------
// Detection

int FaceDetector::detect(const GrayView& img, const DetectOptions& opts, std::vector<FaceBox>& out) {
  out.clear();
  candidates_.clear();
  if (!loaded() || img.empty() || !(opts.scaleFactor > 1.f)) return 0;

  // 1. Optional first downscale: scanning is linear in pixels, and faces in a webcam frame are
  //    far larger than the 24 px the cascade needs.
  GrayView work = img;
  const int longer = std::max(img.width, img.height);
  if (opts.maxInputSide > 0 && longer > opts.maxInputSide) {
    const double s = double(opts.maxInputSide) / longer;
    const int w = std::max(1, int(roundHalfUp(img.width * s))), h = std::max(1, int(roundHalfUp(img.height * s)));
    resizeArea(img, w, h, work_, tapSrc_, tapDst_, tapW_, rowAcc_);
    work = work_.view();
  }
  const double toWork = double(work.width) / img.width;

  // 2. Face size limits in working pixels (OpenCV semantics: windows smaller than minSize are
  //    skipped, the scan stops at the first window larger than maxSize or the image).
  const int minFace = opts.minSize > 0 ? opts.minSize : std::max(24, int(roundHalfUp(0.08 * std::min(img.width, img.height))));
  const int minWin = int(roundHalfUp(minFace * toWork));
  const int maxWinW = opts.maxSize > 0 ? int(roundHalfUp(opts.maxSize * toWork)) : work.width;
  const int maxWinH = opts.maxSize > 0 ? int(roundHalfUp(opts.maxSize * toWork)) : work.height;

  // 3. Integral buffers sized for the working image; every level fits inside them.
  const int stride = work.width + 1;
  const size_t cells = size_t(stride) * size_t(work.height + 1);
  if (sum_.size() < cells) {
    sum_.resize(cells);
    sqsum_.resize(cells);
  }
  if (stride != stride_) compile(stride);

  // 4. Pyramid: like OpenCV, resample the working image to W/factor for every factor (not a
  //    chain of resizes), scanning with a 2 px step below factor 2 and 1 px above.
  for (double factor = 1;; factor *= double(opts.scaleFactor)) {
    const int winW = int(std::lrint(winW_ * factor)), winH = int(std::lrint(winH_ * factor));
    if (winW > maxWinW || winH > maxWinH || winW > work.width || winH > work.height) break;
    if (winW < minWin || winH < minWin) continue;
    const float sc = float(factor);
    const int lw = int(std::lrintf(float(work.width) / sc)), lh = int(std::lrintf(float(work.height) / sc));
    GrayView level = work;
    if (lw != work.width || lh != work.height) {
      resizeBilinear(work, lw, lh, level_, colOfs_, colW_);
      level = level_.view();
    }
    integral(level, stride_, sum_.data(), sqsum_.data());
    scanLevel(lw, lh, sc, sc >= 2.f ? 1 : 2);
  }

  // 5. Merge, clip to the image (cv::CascadeClassifier's clipObjects) and map back to input pixels.
  groupCandidates(opts.minNeighbors, 0.2);  // OpenCV's GROUP_EPS
  const float backX = float(img.width) / work.width, backY = float(img.height) / work.height;
  for (size_t i = 0; i < groups_.size(); ++i) {
    const IRect& r = groups_[i];
    const int x0 = std::max(r.x, 0), y0 = std::max(r.y, 0);
    const int x1 = std::min(r.x + r.w, work.width), y1 = std::min(r.y + r.h, work.height);
    if (x1 <= x0 || y1 <= y0) continue;
    out.push_back({x0 * backX, y0 * backY, (x1 - x0) * backX, (y1 - y0) * backY, float(counts_[i])});
  }
  std::sort(out.begin(), out.end(), [](const FaceBox& a, const FaceBox& b) {
    if (a.score != b.score) return a.score > b.score;
    if (a.w * a.h != b.w * b.h) return a.w * a.h > b.w * b.h;
    return a.y != b.y ? a.y < b.y : a.x < b.x;  // deterministic order for exact ties
  });
  return int(out.size());
}

}  // namespace aumotion
