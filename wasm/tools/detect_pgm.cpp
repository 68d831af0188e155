// Native test driver for the face detector: loads models/face_detector.bin, runs it on binary PGM
// (P5) files and prints one JSON line per image:
//   {"file": "...", "width": W, "height": H, "ms": t, "faces": [[x, y, w, h, score], ...]}
// Files come from the command line, or one path per line on stdin when none are given.
//
// Build: g++ -O2 -std=c++17 -Iwasm/src wasm/tools/detect_pgm.cpp wasm/src/face_detector.cpp -o detect_pgm
// Options: --model PATH  --scale F  --min-neighbors N  --min-size N  --max-size N
//          --max-side F  --repeat N (time N runs after one warm-up run; default 1, no warm-up)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <vector>

#include "face_detector.hpp"

using namespace aumotion;

namespace {

bool readFile(const std::string& path, std::vector<uint8_t>& out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  out.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  return true;
}

// Skips whitespace and '#' comments between PGM header fields.
size_t skipSpace(const std::vector<uint8_t>& b, size_t i) {
  while (i < b.size()) {
    if (b[i] == '#') {
      while (i < b.size() && b[i] != '\n') ++i;
    } else if (b[i] == ' ' || b[i] == '\t' || b[i] == '\r' || b[i] == '\n') {
      ++i;
    } else {
      break;
    }
  }
  return i;
}

bool headerInt(const std::vector<uint8_t>& b, size_t& i, int& v) {
  i = skipSpace(b, i);
  if (i >= b.size() || b[i] < '0' || b[i] > '9') return false;
  long x = 0;
  while (i < b.size() && b[i] >= '0' && b[i] <= '9' && x < 1000000) x = x * 10 + (b[i++] - '0');
  v = int(x);
  return true;
}

// Reads an 8-bit binary PGM into `img`.
bool readPgm(const std::string& path, GrayImage& img, std::string& error) {
  std::vector<uint8_t> b;
  if (!readFile(path, b)) return error = "cannot read file", false;
  if (b.size() < 2 || b[0] != 'P' || b[1] != '5') return error = "not a binary PGM (P5)", false;
  size_t i = 2;
  int w, h, maxval;
  if (!headerInt(b, i, w) || !headerInt(b, i, h) || !headerInt(b, i, maxval)) return error = "bad PGM header", false;
  if (w <= 0 || h <= 0 || maxval != 255) return error = "unsupported PGM (need 8-bit)", false;
  ++i;  // the single whitespace byte after maxval
  if (b.size() < i + size_t(w) * size_t(h)) return error = "truncated PGM", false;
  img.resize(w, h);
  std::memcpy(img.data(), b.data() + i, size_t(w) * size_t(h));
  return true;
}

std::string jsonEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) o += c;
  }
  return o;
}

void printResult(const std::string& path, const GrayImage& img, double ms, const std::vector<FaceBox>& faces) {
  std::printf("{\"file\": \"%s\", \"width\": %d, \"height\": %d, \"ms\": %.4f, \"faces\": [", jsonEscape(path).c_str(),
              img.width(), img.height(), ms);
  for (size_t k = 0; k < faces.size(); ++k) {
    const FaceBox& f = faces[k];
    std::printf("%s[%.3f, %.3f, %.3f, %.3f, %g]", k ? ", " : "", f.x, f.y, f.w, f.h, f.score);
  }
  std::printf("]}\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::string modelPath = "models/face_detector.bin";
  DetectOptions opts;
  int repeat = 1;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool hasValue = i + 1 < argc;
    if (a == "--model" && hasValue) modelPath = argv[++i];
    else if (a == "--scale" && hasValue) opts.scaleFactor = std::strtof(argv[++i], nullptr);
    else if (a == "--min-neighbors" && hasValue) opts.minNeighbors = std::atoi(argv[++i]);
    else if (a == "--min-size" && hasValue) opts.minSize = std::atoi(argv[++i]);
    else if (a == "--max-size" && hasValue) opts.maxSize = std::atoi(argv[++i]);
    else if (a == "--max-side" && hasValue) opts.maxInputSide = std::strtof(argv[++i], nullptr);
    else if (a == "--repeat" && hasValue) repeat = std::max(1, std::atoi(argv[++i]));
    else if (a.rfind("--", 0) == 0) return std::fprintf(stderr, "unknown option %s\n", a.c_str()), 2;
    else files.push_back(a);
  }
  if (files.empty())
    for (std::string line; std::getline(std::cin, line);)
      if (!line.empty()) files.push_back(line);

  std::vector<uint8_t> model;
  if (!readFile(modelPath, model)) return std::fprintf(stderr, "cannot read %s\n", modelPath.c_str()), 1;
  FaceDetector detector;
  std::string error;
  if (!detector.load(model.data(), model.size(), &error)) return std::fprintf(stderr, "%s\n", error.c_str()), 1;

  GrayImage img;
  std::vector<FaceBox> faces;
  for (const std::string& path : files) {
    if (!readPgm(path, img, error)) {
      std::printf("{\"file\": \"%s\", \"error\": \"%s\"}\n", jsonEscape(path).c_str(), error.c_str());
      continue;
    }
    if (repeat > 1) detector.detect(img.view(), opts, faces);  // warm-up: buffers sized, caches hot
    const auto t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < repeat; ++r) detector.detect(img.view(), opts, faces);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / repeat;
    printResult(path, img, ms, faces);
  }
  return 0;
}
