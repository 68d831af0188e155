// libFuzzer target for the core's untrusted inputs: model files (SDM, detector) and the tracker's
// C ABI (frames of any size and content, arbitrary boxes and landmark values, NaN/inf included).
// Built and run for a bounded time by tests/fuzz.test.js:
//   clang++-14 -g -O1 -fsanitize=fuzzer,address,undefined -Iwasm/src wasm/src/*.cpp wasm/tests/fuzz_core.cpp
// The first input byte picks the target. Model mutations get their CRC32 fixed up, so the fuzzer
// reaches the parsers instead of stopping at the checksum.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>
#include "byte_reader.hpp"
#include "face_detector.hpp"
#include "sdm_model.hpp"

extern "C" {
void* au_tracker_create();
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
  for (int k = 0; k < 3; ++k) au_tracker_process(tracker(), w, h, channels);
  au_tracker_crop(tracker(), w, h, channels, 16 + data[2] % 100);
  au_tracker_process(tracker(), w + 1, h, channels);  // size mismatch must be rejected
}

void fuzzBox(const uint8_t* data, size_t size) {
  if (size < 16 + 3) return;
  float box[4];
  std::memcpy(box, data, 16);
  const int w = 8 + data[16] % 100, h = 8 + data[17] % 100;
  uint8_t* buf = au_tracker_frame_buffer(tracker(), w, h, 1);
  for (int i = 0; i < w * h; ++i) buf[i] = data[18 + i % (size - 18)];
  au_tracker_fit_box(tracker(), w, h, 1, box[0], box[1], box[2], box[3], data[18] & 1);
}

void fuzzPose(const uint8_t* data, size_t size) {
  float pts[136] = {};
  std::memcpy(pts, data, size < sizeof(pts) ? size : sizeof(pts));
  float out[11];
  au_solve_pose(pts, 640, 480, out);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t which = data[0] % 5;
  ++data;
  --size;
  std::string err;
  switch (which) {
    case 0: { auto v = withCrc(data, size); aumotion::SdmModel m; m.load(v.data(), v.size(), &err); break; }
    case 1: { auto v = withCrc(data, size); aumotion::FaceDetector d; d.load(v.data(), v.size(), &err); break; }
    case 2: fuzzFrame(data, size); break;
    case 3: fuzzBox(data, size); break;
    default: fuzzPose(data, size); break;
  }
  return 0;
}
