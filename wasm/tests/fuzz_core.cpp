// libFuzzer target for the core's untrusted inputs: model files (SDM, detector) and the tracker's
// C ABI (frames of any size and content, arbitrary boxes and landmark values, NaN/inf included,
// options, intrinsics and sizes on a tracker without models). Every call of the C API that fails
// must leave a reason in au_tracker_error: an empty one aborts, so the fuzzer reports it.
// Built and run for a bounded time by tests/fuzz.test.js:
//   clang++-14 -g -O1 -fsanitize=fuzzer,address,undefined -Iwasm/src wasm/src/*.cpp wasm/tests/fuzz_core.cpp
// The first input byte picks the target. Model mutations get their CRC32 fixed up, so the fuzzer
// reaches the parsers instead of stopping at the checksum.
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>
#include "abi.hpp"
#include "byte_reader.hpp"
#include "face_detector.hpp"
#include "sdm_model.hpp"

extern "C" {
void* au_tracker_create();
const char* au_tracker_error(void*);
int au_tracker_set_option(void*, int, float);
int au_tracker_set_intrinsics(void*, float, float, float, float);
int au_tracker_load_sdm(void*, const uint8_t*, int);
int au_tracker_load_detector(void*, const uint8_t*, int);
uint8_t* au_tracker_frame_buffer(void*, int, int, int);
int au_tracker_process(void*, int, int, int);
int au_tracker_fit_box(void*, int, int, int, float, float, float, float, int);
uint8_t* au_tracker_crop(void*, int, int, int, int);
int au_solve_pose(const float*, int, int, float*);
}

namespace {

std::vector<uint8_t> readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}

void* tracker() {
  static void* t = [] {
    const char* dir = std::getenv("AUMOTION_MODELS");
    const std::string root = dir ? dir : "models";
    void* h = au_tracker_create();
    auto sdm = readFile(root + "/sdm68.bin"), det = readFile(root + "/face_detector.bin");
    if (au_tracker_load_sdm(h, sdm.data(), int(sdm.size())) || au_tracker_load_detector(h, det.data(), int(det.size()))) std::abort();
    return h;
  }();
  return t;
}

// A tracker with no models (for options and sizes: settings fuzzed here never reach tracker()).
void* bareTracker() {
  static void* t = au_tracker_create();
  return t;
}

// A failed call (rc < 0, or a null pointer) must have said why.
void expectReason(void* h, bool failed, const char* call) {
  if (!failed) return;
  const char* e = au_tracker_error(h);
  if (!e || !*e) {
    std::fprintf(stderr, "%s failed without an error message\n", call);
    std::abort();
  }
}

// The bytes as a model file: the mutated payload with a valid envelope checksum.
std::vector<uint8_t> withCrc(const uint8_t* data, size_t size) {
  std::vector<uint8_t> v(data, data + size);
  if (v.size() >= 12) {
    const uint32_t c = aumotion::crc32(v.data(), v.size() - 4);
    std::memcpy(v.data() + v.size() - 4, &c, 4);
  }
  return v;
}

void fuzzFrame(const uint8_t* data, size_t size) {
  if (size < 4) return;
  const int w = 1 + data[0] % 160, h = 1 + data[1] % 120, channels = (data[2] & 1) ? 4 : 1;
  uint8_t* buf = au_tracker_frame_buffer(tracker(), w, h, channels);
  const size_t n = size_t(w) * h * channels;
  for (size_t i = 0; i < n; ++i) buf[i] = data[3 + i % (size - 3)];
  for (int k = 0; k < 3; ++k) expectReason(tracker(), au_tracker_process(tracker(), w, h, channels) < 0, "au_tracker_process");
  expectReason(tracker(), !au_tracker_crop(tracker(), w, h, channels, 16 + data[2] % 100), "au_tracker_crop");
  // Larger than the buffer (unless an earlier frame grew it): rejected, with a reason.
  expectReason(tracker(), au_tracker_process(tracker(), w + 1, h, channels) < 0, "au_tracker_process (w + 1)");
}

void fuzzBox(const uint8_t* data, size_t size) {
  if (size < 16 + 3) return;
  float box[4];
  std::memcpy(box, data, 16);
  const int w = 8 + data[16] % 100, h = 8 + data[17] % 100;
  uint8_t* buf = au_tracker_frame_buffer(tracker(), w, h, 1);
  for (int i = 0; i < w * h; ++i) buf[i] = data[18 + i % (size - 18)];
  expectReason(tracker(), au_tracker_fit_box(tracker(), w, h, 1, box[0], box[1], box[2], box[3], data[18] & 1) < 0, "au_tracker_fit_box");
}

// A size from one byte: small values both signs, and the edges (0, 8192, 8193, INT_MAX, INT_MIN).
int fuzzSide(uint8_t b) {
  static const int edges[] = {0, 8192, 8193, INT_MAX, INT_MIN, -1, 1, 100000};
  return b >= 248 ? edges[b - 248] : int(int8_t(b));
}

// Options, intrinsics, frame sizes and channels, on a tracker without models (so every process
// and fit fails, each with a reason), and the same calls without a tracker.
void fuzzSettings(const uint8_t* data, size_t size) {
  if (size < 4 * 5 + 4) return;
  float v[5];
  std::memcpy(v, data, sizeof(v));
  const uint8_t* b = data + sizeof(v);
  void* t = bareTracker();
  const int key = int(int8_t(b[0]));
  expectReason(t, au_tracker_set_option(t, key, v[0]) < 0, "au_tracker_set_option");
  expectReason(t, au_tracker_set_intrinsics(t, v[1], v[2], v[3], v[4]) < 0, "au_tracker_set_intrinsics");
  const int w = fuzzSide(b[1]), h = fuzzSide(b[2]), channels = int(int8_t(b[3])) % 6;
  expectReason(t, !au_tracker_frame_buffer(t, w, h, channels), "au_tracker_frame_buffer");
  expectReason(t, au_tracker_process(t, w, h, channels) < 0, "au_tracker_process (no models)");
  expectReason(t, au_tracker_fit_box(t, w, h, channels, v[1], v[2], v[3], v[4], 1) < 0, "au_tracker_fit_box (no models)");
  expectReason(t, !au_tracker_crop(t, w, h, channels, key), "au_tracker_crop (no models)");
  expectReason(nullptr, au_tracker_set_option(nullptr, key, v[0]) < 0, "au_tracker_set_option (null)");
  expectReason(nullptr, au_tracker_process(nullptr, w, h, channels) < 0, "au_tracker_process (null)");
  expectReason(nullptr, !au_tracker_frame_buffer(nullptr, w, h, channels), "au_tracker_frame_buffer (null)");
  float pts[136];
  for (int i = 0; i < 136; ++i) pts[i] = v[i % 5];
  float out[aumotion::abi::kPoseSize];
  expectReason(nullptr, au_solve_pose(pts, w, h, out) < 0, "au_solve_pose");
}

void fuzzPose(const uint8_t* data, size_t size) {
  float pts[136] = {};
  std::memcpy(pts, data, size < sizeof(pts) ? size : sizeof(pts));
  float out[aumotion::abi::kPoseSize];
  expectReason(nullptr, au_solve_pose(pts, 640, 480, out) < 0, "au_solve_pose");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t which = data[0] % 6;
  ++data;
  --size;
  std::string err;
  switch (which) {
    case 0: { auto v = withCrc(data, size); aumotion::SdmModel m; m.load(v.data(), v.size(), &err); break; }
    case 1: { auto v = withCrc(data, size); aumotion::FaceDetector d; d.load(v.data(), v.size(), &err); break; }
    case 2: fuzzFrame(data, size); break;
    case 3: fuzzBox(data, size); break;
    case 4: fuzzPose(data, size); break;
    default: fuzzSettings(data, size); break;
  }
  return 0;
}
