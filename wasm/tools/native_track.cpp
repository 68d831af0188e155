// Native twin of the WASM tracker for tests: reads raw RGBA frames and prints one JSON line of
// landmarks per frame, through the same C ABI the browser uses.
//   native_track <sdm68.bin> <face_detector.bin> <width> <height> <frames.rgba>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <vector>
#include "abi.hpp"

extern "C" {
void* au_tracker_create();
int au_tracker_load_sdm(void*, const unsigned char*, int);
int au_tracker_load_detector(void*, const unsigned char*, int);
const char* au_tracker_error(void*);
unsigned char* au_tracker_frame_buffer(void*, int, int, int);
int au_tracker_process(void*, int, int, int);
const float* au_tracker_result(void*);
}

static std::vector<unsigned char> readFile(const char* path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(f), {});
}

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: native_track sdm.bin detector.bin width height frames.rgba\n");
    return 2;
  }
  void* t = au_tracker_create();
  auto sdm = readFile(argv[1]), det = readFile(argv[2]);
  if (au_tracker_load_sdm(t, sdm.data(), int(sdm.size())) || au_tracker_load_detector(t, det.data(), int(det.size()))) {
    std::fprintf(stderr, "%s\n", au_tracker_error(t));
    return 1;
  }
  const int w = std::atoi(argv[3]), h = std::atoi(argv[4]);
  auto frames = readFile(argv[5]);
  const size_t frameBytes = size_t(w) * h * 4;
  double totalMs = 0;
  int count = 0;
  for (size_t off = 0; off + frameBytes <= frames.size(); off += frameBytes, ++count) {
    std::memcpy(au_tracker_frame_buffer(t, w, h, 4), frames.data() + off, frameBytes);
    const auto t0 = std::chrono::steady_clock::now();
    au_tracker_process(t, w, h, 4);
    totalMs += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    using aumotion::abi::Result;
    const float* r = au_tracker_result(t);
    const float* lm = r + aumotion::abi::offset(Result::landmarks);
    std::printf("{\"face\":%d,\"confidence\":%.9g,\"landmarks\":[", int(r[aumotion::abi::offset(Result::face)]),
                r[aumotion::abi::offset(Result::confidence)]);
    for (int i = 0; i < aumotion::abi::length(Result::landmarks); ++i) std::printf(i ? ",%.9g" : "%.9g", lm[i]);
    std::printf("]}\n");
  }
  if (count) std::fprintf(stderr, "native process: %.3f ms/frame over %d frames\n", totalMs / count, count);
  return 0;
}
