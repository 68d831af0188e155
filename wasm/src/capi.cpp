// The C ABI of the core, exported to JavaScript (emscripten) and to native tools.
// Every entry point validates its arguments and reports errors as codes plus a message (every
// failure sets the text au_tracker_error returns), so a bad call from JS can never corrupt memory
// or abort the module. The layouts, option keys, modes and codes are defined once, in abi.hpp, and
// reported to callers at run time by au_abi_json().
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>
#include <vector>
#include "abi.hpp"
#include "face_crop.hpp"
#include "yuv_frame.hpp"
#include "face_tracker.hpp"

using namespace aumotion;

namespace {

using abi::Result;
using abi::Pose;
using abi::Option;
constexpr int kMaxSide = abi::kMaxFrameSide;
constexpr int kResSize = abi::kResultSize;
constexpr int kOk = int(abi::Status::ok), kErrArgs = int(abi::Status::args), kErrModel = int(abi::Status::model),
              kErrNotReady = int(abi::Status::notReady), kErrSize = int(abi::Status::size);

// abi.hpp's field lengths are those of the C++ results they are copied from.
constexpr int floats(size_t bytes) { return int(bytes / sizeof(float)); }
static_assert(abi::length(Result::landmarks) == floats(sizeof(Shape68::p)) && abi::length(Result::box) == floats(sizeof(Box)),
              "abi.hpp: landmarks and box of FrameResult");
static_assert(abi::length(Result::quaternion) == floats(sizeof(HeadPose::quaternion)) &&
              abi::length(Result::yawPitchRoll) == floats(sizeof(HeadPose::yawPitchRoll)) &&
              abi::length(Result::translation) == floats(sizeof(HeadPose::translation)) &&
              abi::length(Result::face) == 1 && abi::length(Result::mode) == 1 && abi::length(Result::confidence) == 1 &&
              abi::length(Result::reprojectionError) == 1 && abi::length(Result::poseOk) == 1,
              "abi.hpp: the result's pose fields are HeadPose's");
static_assert(abi::length(Pose::quaternion) == abi::length(Result::quaternion) &&
              abi::length(Pose::yawPitchRoll) == abi::length(Result::yawPitchRoll) &&
              abi::length(Pose::translation) == abi::length(Result::translation) && abi::length(Pose::reprojectionError) == 1,
              "abi.hpp: au_solve_pose's fields are HeadPose's");
static_assert(int(abi::Mode::none) == int(TrackMode::None) && int(abi::Mode::detected) == int(TrackMode::Detected) &&
              int(abi::Mode::tracked) == int(TrackMode::Tracked) && int(abi::Mode::count) == 3, "abi.hpp: modes are TrackMode");

constexpr int at(Result f) { return abi::offset(f); }
constexpr int at(Pose f) { return abi::offset(f); }

// The error of the last failed call that had no tracker to hold it (a null handle, au_tracker_create,
// au_solve_pose): au_tracker_error(NULL) returns it.
thread_local std::string gLastError;

struct Handle {
  FaceTracker tracker;
  std::vector<uint8_t> frame;  // RGBA or gray input written by the caller, reused across frames
  std::vector<uint8_t> yuv;    // a decoded video frame (4:2:0) written by the caller, converted into `frame`
  // A frame loaded as YUV (au_tracker_load_yuv) is converted into `frame` only where it is read (ensureRgba):
  // `yuvDone` is the part converted so far, `yuvPending` whether some is not.
  YuvFormat yuvFormat;
  int yuvWidth = 0, yuvHeight = 0;
  bool yuvPending = false;
  PixelRect yuvDone;
  GrayImage gray;
  float result[kResSize] = {};
  std::vector<uint8_t> crop;   // last aligned face crop, RGB
  std::string error;
};

// Every failure goes through here: the code is returned, the reason kept for au_tracker_error.
int fail(Handle* h, int code, std::string message) {
  (h ? h->error : gLastError) = std::move(message);
  return code;
}
template <class T>
T* failNull(Handle* h, std::string message) {
  fail(h, kErrArgs, std::move(message));
  return nullptr;
}

void writeResult(Handle& h, const FrameResult& r) {
  float* o = h.result;
  std::memset(o, 0, sizeof(h.result));
  o[at(Result::face)] = r.face ? 1.f : 0.f;
  o[at(Result::mode)] = float(int(r.mode));
  o[at(Result::confidence)] = r.confidence;
  if (r.mode == TrackMode::None) return;  // fitBox reports its fit even when rejected (face = 0)
  float* box = o + at(Result::box);
  box[0] = r.box.x; box[1] = r.box.y; box[2] = r.box.w; box[3] = r.box.h;
  std::memcpy(o + at(Result::landmarks), r.landmarks.p, sizeof(r.landmarks.p));
  std::memcpy(o + at(Result::quaternion), r.pose.quaternion, sizeof(r.pose.quaternion));
  std::memcpy(o + at(Result::yawPitchRoll), r.pose.yawPitchRoll, sizeof(r.pose.yawPitchRoll));
  std::memcpy(o + at(Result::translation), r.pose.translation, sizeof(r.pose.translation));
  o[at(Result::reprojectionError)] = r.pose.reprojRms;
  o[at(Result::poseOk)] = r.pose.ok ? 1.f : 0.f;
}

using ModelLoader = bool (FaceTracker::*)(const uint8_t*, size_t, std::string*);

int loadModel(void* p, const uint8_t* bytes, int size, const char* what, ModelLoader load) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, std::string(what) + ": null tracker");
  if (!bytes || size <= 0) return fail(h, kErrModel, std::string(what) + ": the file is empty");
  h->error.clear();
  if ((h->tracker.*load)(bytes, size_t(size), &h->error)) return kOk;
  if (h->error.empty()) h->error = std::string(what) + ": the file cannot be loaded";
  return kErrModel;
}

bool validSize(int w, int h) { return w > 0 && h > 0 && w <= kMaxSide && h <= kMaxSide; }

// Error messages: the parts joined, numbers as decimal text.
std::string cat(std::initializer_list<std::string_view> parts) {
  std::string s;
  for (std::string_view p : parts) s.append(p.data(), p.size());
  return s;
}
std::string str(int v) { return std::to_string(v); }

// A face box the core fits from: finite, abi::kMinBoxSide px to kMaxBoxScale x the frame's longer side,
// centred within one frame of the frame. Anything else cannot hold a face, and would push the fit far
// outside float precision. boxRule() says so, from the same constants.
constexpr int kMaxBoxScale = 4;
bool fittableBox(float x, float y, float bw, float bh, int w, int h) {
  const float side = float(w > h ? w : h), cx = x + bw / 2, cy = y + bh / 2;
  return std::isfinite(x) && std::isfinite(y) && std::isfinite(bw) && std::isfinite(bh) && bw >= abi::kMinBoxSide &&
         bh >= abi::kMinBoxSide && bw <= kMaxBoxScale * side && bh <= kMaxBoxScale * side && cx >= -float(w) &&
         cx <= 2.0f * w && cy >= -float(h) && cy <= 2.0f * h;
}
std::string boxRule() {
  return cat({"must be finite, ", str(abi::kMinBoxSide), " px to ", str(kMaxBoxScale), "x the frame in size, and centred near the frame"});
}

// Why a frame of w x h x channels cannot be used (empty when it can); `buffer` = bytes the tracker
// holds, or -1 where the buffer is about to be made. (8192 x 8192 x 4 bytes fit an int.)
std::string frameProblem(int w, int hgt, int channels, int buffer) {
  if (!validSize(w, hgt)) {
    return cat({"frame size ", str(w), "x", str(hgt), " is not between 1x1 and ", str(kMaxSide), "x", str(kMaxSide)});
  }
  if (channels != 1 && channels != 4) return cat({"channels must be 1 (gray) or 4 (RGBA), not ", str(channels)});
  const int need = w * hgt * channels;
  if (buffer >= 0 && buffer < need) {
    return cat({"a ", str(w), "x", str(hgt), " frame of ", str(channels), " channels needs ", str(need),
                " bytes, but the frame buffer holds ", str(buffer), " (call au_tracker_frame_buffer with this size first)"});
  }
  return {};
}

// The RGBA of `need` in the frame buffer, for a frame loaded as YUV: while tracking only the region around the
// face is read (most of a webcam frame is not face), so the first read converts just that; a read beyond
// what is converted converts the whole frame.
void ensureRgba(Handle& h, const PixelRect& need) {
  if (!h.yuvPending) return;
  const int w = h.yuvWidth, hgt = h.yuvHeight;
  const PixelRect n = need.clipped(w, hgt), d = h.yuvDone;
  if (n.x0 >= n.x1 || n.y0 >= n.y1 || (n.x0 >= d.x0 && n.y0 >= d.y0 && n.x1 <= d.x1 && n.y1 <= d.y1)) return;
  const bool nothingYet = d.x0 >= d.x1;
  h.yuvDone = yuvToRgba(h.yuv.data(), w, hgt, h.yuvFormat, nothingYet ? n : PixelRect{0, 0, w, hgt}, h.frame.data());
  h.yuvPending = !h.yuvDone.covers(w, hgt);
}
void ensureRgba(Handle& h) { ensureRgba(h, PixelRect{0, 0, h.yuvWidth, h.yuvHeight}); }

// Gray view of the frame buffer (converting RGBA in place into the reused gray image); on failure
// the reason is in h.error.
bool frameView(Handle& h, int w, int hgt, int channels, GrayView& view) {
  std::string problem = frameProblem(w, hgt, channels, int(h.frame.size()));
  if (!problem.empty()) {
    fail(&h, kErrSize, std::move(problem));
    return false;
  }
  if (channels == 1) {
    view = GrayView{h.frame.data(), w, hgt, w};
  } else {
    ensureRgba(h);
    rgbaToGray(h.frame.data(), w, hgt, h.gray);
    view = h.gray.view();
  }
  return true;
}

// One frame of a sequence through the tracker (process: track or detect; track: tracking only):
// the checks every frame entry point makes, then the result. 1 = a face, 0 = none, < 0 = error.
using FrameStep = const FrameResult& (FaceTracker::*)(const GrayView&);
int frameStep(void* p, int w, int hgt, int channels, const char* entry, FrameStep step) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, std::string(entry) + ": null tracker");
  if (!h->tracker.ready()) return fail(h, kErrNotReady, "tracker models are not loaded");
  // While tracking, an RGBA frame is first converted to grey only around the face (most of a webcam
  // frame is not face); the whole frame only when that fit needs more, or to detect.
  if (channels == 4 && h->tracker.tracking() && frameProblem(w, hgt, channels, int(h->frame.size())).empty()) {
    const PixelRect region = h->tracker.trackingRegion(w, hgt);
    ensureRgba(*h, region);
    rgbaToGray(h->frame.data(), w, hgt, h->gray, region);
    const bool lostIsFinal = step == &FaceTracker::track;
    if (const FrameResult* r = h->tracker.trackInRegion(h->gray.view(), region, lostIsFinal)) {
      writeResult(*h, *r);
      return h->result[at(Result::face)] > 0 ? 1 : 0;
    }
  }
  GrayView view;
  if (!frameView(*h, w, hgt, channels, view)) return kErrSize;
  writeResult(*h, (h->tracker.*step)(view));
  return h->result[at(Result::face)] > 0 ? 1 : 0;
}

// The ABI of abi.hpp as JSON (au_abi_json), built once from tables the X-macros fill.
struct AbiEntry {
  const char* name;
  int offset;  // -1: none (a plain name -> value entry)
  int value;   // the length of a field, or the value of a name
};
constexpr AbiEntry kAbiResult[] = {
#define AU_X(name, length) {#name, abi::offset(Result::name), length},
    AU_RESULT_FIELDS(AU_X)
#undef AU_X
};
constexpr AbiEntry kAbiPose[] = {
#define AU_X(name, length) {#name, abi::offset(Pose::name), length},
    AU_POSE_FIELDS(AU_X)
#undef AU_X
};
constexpr AbiEntry kAbiOptions[] = {
#define AU_X(name) {#name, -1, int(Option::name)},
    AU_OPTIONS(AU_X)
#undef AU_X
};
constexpr AbiEntry kAbiStatus[] = {
#define AU_X(name, value) {#name, -1, value},
    AU_ERRORS(AU_X)
#undef AU_X
};
constexpr AbiEntry kAbiYuvLayouts[] = {
#define AU_X(name, value) {#name, -1, value},
    AU_YUV_LAYOUTS(AU_X)
#undef AU_X
};
constexpr AbiEntry kAbiYuvMatrices[] = {
#define AU_X(name, value) {#name, -1, value},
    AU_YUV_MATRICES(AU_X)
#undef AU_X
};
#define AU_X(name, value) static_assert(int(YuvLayout::name) == value, "abi.hpp AU_YUV_LAYOUTS: the codes are YuvLayout's");
AU_YUV_LAYOUTS(AU_X)
#undef AU_X
static_assert(int(YuvMatrix::Bt601) == 1 && int(YuvMatrix::Bt709) == 2, "abi.hpp AU_YUV_MATRICES: the codes are YuvMatrix's");
constexpr const char* kAbiModes[] = {
#define AU_X(name) #name,
    AU_MODES(AU_X)
#undef AU_X
};

void appendObject(std::string& j, const char* key, const AbiEntry* entries, size_t n) {
  j += ",\"";
  j += key;
  j += "\":{";
  for (size_t i = 0; i < n; ++i) {
    j += i ? ",\"" : "\"";
    j += entries[i].name;
    j += "\":";
    if (entries[i].offset < 0) {
      j += str(entries[i].value);
    } else {
      j += cat({"{\"offset\":", str(entries[i].offset), ",\"length\":", str(entries[i].value), "}"});
    }
  }
  j += "}";
}

std::string buildAbiJson() {
  std::string j = cat({"{\"version\":", str(abi::kVersion), ",\"maxFrameSide\":", str(abi::kMaxFrameSide),
                       ",\"minBoxSide\":", str(abi::kMinBoxSide),
                       ",\"resultSize\":", str(abi::kResultSize), ",\"poseSize\":", str(abi::kPoseSize)});
  appendObject(j, "result", kAbiResult, sizeof(kAbiResult) / sizeof(AbiEntry));
  appendObject(j, "pose", kAbiPose, sizeof(kAbiPose) / sizeof(AbiEntry));
  appendObject(j, "options", kAbiOptions, sizeof(kAbiOptions) / sizeof(AbiEntry));
  appendObject(j, "status", kAbiStatus, sizeof(kAbiStatus) / sizeof(AbiEntry));
  appendObject(j, "yuvLayouts", kAbiYuvLayouts, sizeof(kAbiYuvLayouts) / sizeof(AbiEntry));
  appendObject(j, "yuvMatrices", kAbiYuvMatrices, sizeof(kAbiYuvMatrices) / sizeof(AbiEntry));
  j += ",\"modes\":[";
  for (size_t i = 0; i < sizeof(kAbiModes) / sizeof(kAbiModes[0]); ++i) {
    j += i ? ",\"" : "\"";
    j += kAbiModes[i];
    j += "\"";
  }
  j += "]}";
  return j;
}

}  // namespace

extern "C" {

int au_result_size() { return kResSize; }

// The ABI (result and pose layouts, option keys, modes, return codes, frame size limit) as a JSON
// string owned by the core: read it once, at start-up (web/src/core.js, models/au/tracker.py).
const char* au_abi_json() {
  static const std::string json = buildAbiJson();
  return json.c_str();
}

void* au_tracker_create() {
  void* h = new (std::nothrow) Handle();
  if (!h) fail(nullptr, kErrArgs, "out of memory creating a tracker");
  return h;
}
void au_tracker_destroy(void* p) { delete static_cast<Handle*>(p); }

// Why the last call on this tracker failed; with NULL, why the last call without a tracker failed.
const char* au_tracker_error(void* p) { return p ? static_cast<Handle*>(p)->error.c_str() : gLastError.c_str(); }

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
  if (!h) return failNull<uint8_t>(h, "au_tracker_frame_buffer: null tracker");
  std::string problem = frameProblem(w, hgt, channels, -1);
  if (!problem.empty()) return failNull<uint8_t>(h, std::move(problem));
  const size_t need = size_t(w) * size_t(hgt) * size_t(channels);
  if (h->frame.size() < need) h->frame.resize(need);
  h->yuvPending = false;  // the caller writes a new frame here
  return h->frame.data();
}

// The RGBA frame the tracker holds, to read (a frame loaded as YUV converted whole first); null unless the
// last frame loaded is w x h RGBA.
const uint8_t* au_tracker_frame_rgba(void* p, int w, int hgt) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return failNull<const uint8_t>(h, "au_tracker_frame_rgba: null tracker");
  std::string problem = frameProblem(w, hgt, 4, int(h->frame.size()));
  if (!problem.empty()) return failNull<const uint8_t>(h, std::move(problem));
  ensureRgba(*h);
  return h->frame.data();
}

// The plane layout of a tightly packed w x h frame in `layout` (abi.hpp AU_YUV_LAYOUTS), as VideoFrame.copyTo
// takes it: out[2i], out[2i + 1] = plane i's offset and stride in bytes (i < the count returned), out[6] = the
// frame's bytes (what au_tracker_yuv_buffer holds). Returns the plane count, or args for an unknown layout or
// a frame size out of range.
int au_yuv_planes(int layout, int w, int hgt, int* out) {
  if (!out || !frameProblem(w, hgt, 4, -1).empty()) return kErrArgs;
  const YuvPlanes planes = yuvPlanes(YuvLayout(layout), w, hgt);
  if (planes.count == 0) return kErrArgs;
  for (int i = 0; i < 3; ++i) {
    out[2 * i] = i < planes.count ? int(planes.plane[i].offset) : 0;
    out[2 * i + 1] = i < planes.count ? planes.plane[i].stride : 0;
  }
  out[6] = int(yuvFrameBytes(w, hgt));
  return planes.count;
}

// A buffer for one decoded video frame of w x h in a 4:2:0 layout (yuv_frame.hpp: yuvFrameBytes), owned by
// the tracker and reused: the browser's VideoFrame.copyTo writes into it, then au_tracker_load_yuv.
uint8_t* au_tracker_yuv_buffer(void* p, int w, int hgt) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return failNull<uint8_t>(h, "au_tracker_yuv_buffer: null tracker");
  std::string problem = frameProblem(w, hgt, 4, -1);
  if (!problem.empty()) return failNull<uint8_t>(h, std::move(problem));
  const size_t need = yuvFrameBytes(w, hgt);
  if (h->yuv.size() < need) h->yuv.resize(need);
  return h->yuv.data();
}

// Makes the frame in the YUV buffer (layout and matrix: abi.hpp AU_YUV_LAYOUTS, AU_YUV_MATRICES) the tracker's
// RGBA frame, as if the caller had written it into the frame buffer: then process / track / acquire / crop with
// channels 4. It is converted lazily, only where those read it (ensureRgba).
int au_tracker_load_yuv(void* p, int w, int hgt, int layout, int matrix, int fullRange) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, "au_tracker_load_yuv: null tracker");
  std::string problem = frameProblem(w, hgt, 4, -1);
  if (!problem.empty()) return fail(h, kErrSize, std::move(problem));
  if (h->yuv.size() < yuvFrameBytes(w, hgt)) {
    return fail(h, kErrSize, cat({"a ", str(w), "x", str(hgt), " YUV frame needs ", str(int(yuvFrameBytes(w, hgt))),
                                  " bytes, but the YUV buffer holds ", str(int(h->yuv.size())), " (call au_tracker_yuv_buffer with this size first)"}));
  }
  const YuvFormat format{YuvLayout(layout), YuvMatrix(matrix), fullRange != 0};
  if (!knownYuvFormat(format)) {
    return fail(h, kErrArgs, cat({"unknown YUV layout ", str(layout), " or matrix ", str(matrix), " (abi.hpp AU_YUV_LAYOUTS, AU_YUV_MATRICES)"}));
  }
  const size_t need = size_t(w) * size_t(hgt) * 4;
  if (h->frame.size() < need) h->frame.resize(need);
  // Converted where it is read (ensureRgba), not here.
  h->yuvFormat = format;
  h->yuvWidth = w;
  h->yuvHeight = hgt;
  h->yuvDone = PixelRect{};
  h->yuvPending = true;
  return 0;
}

const float* au_tracker_result(void* p) {
  if (!p) return failNull<const float>(nullptr, "au_tracker_result: null tracker");
  return static_cast<Handle*>(p)->result;
}

int au_tracker_process(void* p, int w, int hgt, int channels) {
  return frameStep(p, w, hgt, channels, "au_tracker_process", &FaceTracker::process);
}

// Fits from a caller-supplied box; prior 0 = landmark bounding box, 1 = detector box.
int au_tracker_fit_box(void* p, int w, int hgt, int channels, float bx, float by, float bw, float bh, int prior) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, "au_tracker_fit_box: null tracker");
  if (!h->tracker.ready()) return fail(h, kErrNotReady, "tracker models are not loaded");
  GrayView view;
  if (!frameView(*h, w, hgt, channels, view)) return kErrSize;
  if (!fittableBox(bx, by, bw, bh, w, hgt)) return fail(h, kErrArgs, "box " + boxRule());
  writeResult(*h, h->tracker.fitBox(view, Box{bx, by, bw, bh}, prior != 0));
  return h->result[at(Result::face)] > 0 ? 1 : 0;
}

// Tracking only (no built-in detector): 1 = the tracked face continues, 0 = none (nothing tracked,
// or lost). A caller with its own detector then calls au_tracker_acquire on the same frame.
int au_tracker_track(void* p, int w, int hgt, int channels) {
  return frameStep(p, w, hgt, channels, "au_tracker_track", &FaceTracker::track);
}

// Acquires a face from caller boxes and keeps tracking it: `boxes` = count x (x, y, w, h, roll),
// best first (at most 64): the face's upright 68-landmark box in pixels, rolled by `roll` radians
// about its centre (web/src/faceDetector.js `upright`). 1 = a box's fit passed the acquire
// threshold and is now tracked, 0 = none did (nothing tracked).
int au_tracker_acquire(void* p, int w, int hgt, int channels, const float* boxes, int count) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, "au_tracker_acquire: null tracker");
  if (!h->tracker.ready()) return fail(h, kErrNotReady, "tracker models are not loaded");
  if (count < 0 || count > 64 || (count > 0 && !boxes)) return fail(h, kErrArgs, "au_tracker_acquire: 0 to 64 boxes");
  GrayView view;
  if (!frameView(*h, w, hgt, channels, view)) return kErrSize;
  Box list[64];
  float rolls[64];
  for (int i = 0; i < count; ++i) {
    const float* b = boxes + 5 * i;
    if (!fittableBox(b[0], b[1], b[2], b[3], w, hgt) || !std::isfinite(b[4])) {
      return fail(h, kErrArgs, cat({"box ", str(i), " ", boxRule(), ", its roll finite"}));
    }
    list[i] = Box{b[0], b[1], b[2], b[3]};
    rolls[i] = b[4];
  }
  writeResult(*h, h->tracker.acquire(view, list, rolls, count));
  return h->result[at(Result::face)] > 0 ? 1 : 0;
}

void au_tracker_reset(void* p) {
  if (p) static_cast<Handle*>(p)->tracker.reset();
}

// Options, keys in abi.hpp AU_OPTIONS: acquire threshold, keep threshold, min eye distance px,
// detector max input side, detector min neighbours, detector scale factor, tracking region margin
// (outer-eye distances). Returns 0, or -1 for an unknown key or a bad value.
int au_tracker_set_option(void* p, int key, float value) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, "au_tracker_set_option: null tracker");
  if (key < 0 || key >= int(Option::count)) return fail(h, kErrArgs, cat({"unknown tracker option key ", str(key)}));
  if (!std::isfinite(value)) return fail(h, kErrArgs, "tracker option values must be finite numbers");
  TrackerOptions& o = h->tracker.options();
  switch (Option(key)) {
    case Option::acquireThreshold: o.acquireThreshold = value; break;
    case Option::keepThreshold: o.keepThreshold = value; break;
    case Option::minEyeDistance: o.minEyeDistance = value; break;
    case Option::detectorMaxInputSide: o.detect.maxInputSide = value; break;
    case Option::detectorMinNeighbors:
      if (value < 0 || value > 50) return fail(h, kErrArgs, "detectorMinNeighbors must be 0 to 50");
      o.detect.minNeighbors = int(value);
      break;
    case Option::detectorScaleFactor:
      if (value <= 1.0f || value > 2.0f) return fail(h, kErrArgs, "detectorScaleFactor must be over 1 and at most 2");
      o.detect.scaleFactor = value;
      break;
    case Option::trackingRegionMargin:
      if (value < 0 || value > 100) return fail(h, kErrArgs, "trackingRegionMargin must be 0 to 100 (outer-eye distances)");
      o.trackingRegionMargin = value;
      break;
    case Option::count: break;
  }
  return kOk;
}

// Intrinsics in pixels (until set, the default from each frame's size). Returns 0, or -1 (and
// changes nothing) unless fx, fy > 0 and cx, cy are finite.
int au_tracker_set_intrinsics(void* p, float fx, float fy, float cx, float cy) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return fail(h, kErrArgs, "au_tracker_set_intrinsics: null tracker");
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(cx) || !std::isfinite(cy)) {
    return fail(h, kErrArgs, "intrinsics need finite fx > 0, fy > 0, cx and cy (pixels)");
  }
  h->tracker.setIntrinsics(CameraIntrinsics{fx, fy, cx, cy});
  return kOk;
}

// Stand-alone EPnP against the mean face: points = 68 x 2 pixels; out = the pose of abi.hpp
// AU_POSE_FIELDS. Returns 0 or an error code (the reason in au_tracker_error(NULL)).
int au_solve_pose(const float* points, int w, int hgt, float* out) {
  if (!points || !out) return fail(nullptr, kErrArgs, "au_solve_pose: null points or out");
  if (!validSize(w, hgt)) {
    return fail(nullptr, kErrArgs, cat({"au_solve_pose: image size ", str(w), "x", str(hgt), " is not between 1x1 and ",
                                        str(kMaxSide), "x", str(kMaxSide)}));
  }
  double obj[kNumLandmarks * 3], img[kNumLandmarks * 2];
  for (int i = 0; i < kNumLandmarks * 3; ++i) obj[i] = kMeanFace3d[i];
  for (int i = 0; i < kNumLandmarks * 2; ++i) img[i] = points[i];
  PoseCV cv{};
  if (!solveEpnp(obj, img, kNumLandmarks, intrinsicsFromImageSize(w, hgt), cv)) {
    return fail(nullptr, kErrArgs, "au_solve_pose: no pose (non-finite or degenerate landmarks)");
  }
  const HeadPose hp = toThreeConvention(cv);
  std::memcpy(out + at(Pose::quaternion), hp.quaternion, sizeof(hp.quaternion));
  std::memcpy(out + at(Pose::yawPitchRoll), hp.yawPitchRoll, sizeof(hp.yawPitchRoll));
  std::memcpy(out + at(Pose::translation), hp.translation, sizeof(hp.translation));
  out[at(Pose::reprojectionError)] = hp.reprojRms;
  return kOk;
}

// Aligned RGB face crop (size x size x 3) of the current frame buffer from the last result's
// landmarks (the AU regressor's input). Returns a pointer into the tracker, or null (the reason
// in au_tracker_error).
uint8_t* au_tracker_crop(void* p, int w, int hgt, int channels, int size) {
  auto* h = static_cast<Handle*>(p);
  if (!h) return failNull<uint8_t>(h, "au_tracker_crop: null tracker");
  if (!h->tracker.result().face) return failNull<uint8_t>(h, "no face in the last frame to crop");
  if (size < kCropMinSize || size > kCropMaxSize) {
    return failNull<uint8_t>(h, cat({"crop size ", str(size), " is not ", str(kCropMinSize), " to ", str(kCropMaxSize)}));
  }
  std::string problem = frameProblem(w, hgt, channels, int(h->frame.size()));
  if (!problem.empty()) return failNull<uint8_t>(h, std::move(problem));
  h->crop.resize(size_t(size) * size * 3);
  const Shape68& lm = h->tracker.result().landmarks;
  if (channels == 4) ensureRgba(*h, cropFootprint(lm, size));
  if (!cropFace(h->frame.data(), w, hgt, channels, lm, size, h->crop.data())) return failNull<uint8_t>(h, "the face crop failed: non-finite landmarks");
  return h->crop.data();
}

const float* au_mean_face3d() { return kMeanFace3d; }

}  // extern "C"
