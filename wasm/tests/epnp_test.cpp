// Native test of the EPnP head-pose solver (wasm/src/epnp.cpp).
// Build: mkdir -p build && g++ -O2 -std=c++17 -Iwasm/src wasm/src/epnp.cpp wasm/tests/epnp_test.cpp -o build/epnp_test
// Synthetic poses of kMeanFace3d are projected with a 640x480 webcam model, perturbed with
// Gaussian pixel noise and solved; the sign conventions of epnp.hpp are checked on poses built
// from their physical meaning (and verified in pixel space) rather than from the Euler formula.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "epnp.hpp"

using namespace aumotion;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
int failures = 0;

void check(bool cond, const char* what) {
  std::printf("  [%s] %s\n", cond ? "ok" : "FAIL", what);
  if (!cond) ++failures;
}

struct Mat3 {
  double m[9];
};

Mat3 mul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c.m[i * 3 + j] += a.m[i * 3 + k] * b.m[k * 3 + j];
  return c;
}

// Right-handed rotations about the axes of the (three.js-like) object/camera frame.
Mat3 rotX(double a) { return {{1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)}}; }
Mat3 rotY(double a) { return {{std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)}}; }
Mat3 rotZ(double a) { return {{std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1}}; }

// Object -> OpenCV camera for a head whose own rotation (in the object/three.js frame) is Rhead:
// R_cv = C * Rhead with C = diag(1,-1,-1) (see epnp.hpp).
Mat3 toCv(const Mat3& Rhead) {
  Mat3 r = Rhead;
  for (int j = 0; j < 3; ++j) r.m[3 + j] = -r.m[3 + j], r.m[6 + j] = -r.m[6 + j];
  return r;
}

// Geodesic angle between two rotations, degrees.
double rotationErrorDeg(const double* A, const double* B) {
  double tr = 0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) tr += A[k * 3 + i] * B[k * 3 + i];  // trace(A^T B)
  return std::acos(std::max(-1.0, std::min(1.0, 0.5 * (tr - 1.0)))) / kDeg;
}

std::vector<double> meanFace() {
  return std::vector<double>(kMeanFace3d, kMeanFace3d + 68 * 3);
}

void project(const std::vector<double>& obj, const Mat3& R, const double t[3], const CameraIntrinsics& K,
             std::vector<double>& img) {
  const int n = int(obj.size() / 3);
  img.resize(2 * n);
  for (int i = 0; i < n; ++i) {
    const double* p = &obj[3 * i];
    double c[3];
    for (int a = 0; a < 3; ++a) c[a] = R.m[a * 3] * p[0] + R.m[a * 3 + 1] * p[1] + R.m[a * 3 + 2] * p[2] + t[a];
    img[2 * i] = K.fx * c[0] / c[2] + K.cx;
    img[2 * i + 1] = K.fy * c[1] / c[2] + K.cy;
  }
}

struct Stats {
  double mean, median, max;
};

Stats summarise(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  double s = 0;
  for (double x : v) s += x;
  return {s / v.size(), v[v.size() / 2], v.back()};
}

// Random pose: yaw/pitch +-45, roll +-30 degrees, distance 400..900 mm, face centre within the
// central part of the frame.
void randomPose(std::mt19937& rng, const CameraIntrinsics& K, Mat3& R, double t[3]) {
  std::uniform_real_distribution<double> yaw(-45, 45), pitch(-45, 45), roll(-30, 30), dist(400, 900);
  std::uniform_real_distribution<double> du(-120, 120), dv(-80, 80);
  R = toCv(mul(mul(rotY(yaw(rng) * kDeg), rotX(-pitch(rng) * kDeg)), rotZ(roll(rng) * kDeg)));
  t[2] = dist(rng);
  t[0] = du(rng) * t[2] / K.fx;
  t[1] = dv(rng) * t[2] / K.fy;
}

bool noiseTable() {
  std::printf("Accuracy, 500 random poses per noise level (kMeanFace3d, 640x480, f=640):\n");
  std::printf("  sigma_px | rot err deg mean / median / max | trans err mm mean / median / max | fails\n");
  const CameraIntrinsics K = intrinsicsFromImageSize(640, 480);
  const std::vector<double> obj = meanFace();
  std::mt19937 rng(12345);
  bool ok = true;
  for (double sigma : {0.0, 0.5, 1.0, 2.0, 4.0}) {
    std::normal_distribution<double> noise(0.0, 1.0);
    std::vector<double> rotErr, transErr, img;
    int fails = 0;
    for (int trial = 0; trial < 500; ++trial) {
      Mat3 R;
      double t[3];
      randomPose(rng, K, R, t);
      project(obj, R, t, K, img);
      if (sigma > 0)
        for (double& v : img) v += sigma * noise(rng);
      PoseCV pose;
      if (!solveEpnp(obj.data(), img.data(), 68, K, pose)) {
        ++fails;
        continue;
      }
      rotErr.push_back(rotationErrorDeg(pose.R, R.m));
      transErr.push_back(std::sqrt((pose.t[0] - t[0]) * (pose.t[0] - t[0]) + (pose.t[1] - t[1]) * (pose.t[1] - t[1]) +
                                   (pose.t[2] - t[2]) * (pose.t[2] - t[2])));
    }
    const Stats r = summarise(rotErr), tr = summarise(transErr);
    std::printf("  %8.1f | %9.5f / %9.5f / %9.5f     | %8.3f / %8.3f / %8.3f       | %d\n", sigma, r.mean, r.median,
                r.max, tr.mean, tr.median, tr.max, fails);
    if (fails) ok = false;
    if (sigma == 0.0) {
      std::printf("    (zero noise, max: %.2e deg, %.2e mm)\n", r.max, tr.max);
      check(r.max < 0.01, "zero noise: max rotation error < 0.01 deg");
      check(tr.max < 0.1, "zero noise: max translation error < 0.1 mm");
    }
    if (sigma == 2.0) check(r.median < 3.0, "2 px noise: median rotation error < 3 deg");
  }
  check(ok, "every solve succeeded");
  return ok;
}

// Solve a pose given as a head rotation (object frame) at 600 mm straight ahead.
HeadPose solveHeadRotation(const Mat3& Rhead, std::vector<double>* imgOut = nullptr) {
  const CameraIntrinsics K = intrinsicsFromImageSize(640, 480);
  const std::vector<double> obj = meanFace();
  const double t[3] = {0, 0, 600};
  std::vector<double> img;
  project(obj, toCv(Rhead), t, K, img);
  if (imgOut) *imgOut = img;
  PoseCV pose;
  solveEpnp(obj.data(), img.data(), 68, K, pose);
  return toThreeConvention(pose);
}

void conventionChecks() {
  std::printf("Conventions:\n");
  const Mat3 I = {{1, 0, 0, 0, 1, 0, 0, 0, 1}};
  std::vector<double> front, img;
  HeadPose h = solveHeadRotation(I, &front);
  std::printf("  frontal: ypr = (%.4f, %.4f, %.4f) deg, q = (%.5f, %.5f, %.5f, %.5f), t = (%.2f, %.2f, %.2f) mm\n",
              h.yawPitchRoll[0], h.yawPitchRoll[1], h.yawPitchRoll[2], h.quaternion[0], h.quaternion[1],
              h.quaternion[2], h.quaternion[3], h.translation[0], h.translation[1], h.translation[2]);
  check(h.ok && std::fabs(h.yawPitchRoll[0]) < 1e-3 && std::fabs(h.yawPitchRoll[1]) < 1e-3 &&
            std::fabs(h.yawPitchRoll[2]) < 1e-3,
        "frontal face: yaw = pitch = roll = 0");
  check(std::fabs(h.quaternion[0]) < 1e-5 && std::fabs(h.quaternion[1]) < 1e-5 && std::fabs(h.quaternion[2]) < 1e-5 &&
            std::fabs(h.quaternion[3] - 1) < 1e-5,
        "frontal face: quaternion = (0, 0, 0, 1)");
  check(std::fabs(h.translation[2] + 600) < 1e-3, "frontal face: translation z = -600 mm (three.js, in front)");
  check(front[2 * 45] > front[2 * 36], "frontal face: subject's left eye corner (45) is on the image right");

  // Subject turns to their left: the face's forward axis (+z) swings toward the subject's left (+x).
  h = solveHeadRotation(rotY(20 * kDeg), &img);
  std::printf("  turn to subject's left 20 deg: ypr = (%.3f, %.3f, %.3f)\n", h.yawPitchRoll[0], h.yawPitchRoll[1],
              h.yawPitchRoll[2]);
  auto noseOffsetX = [](const std::vector<double>& im) { return im[2 * 30] - 0.5 * (im[2 * 36] + im[2 * 45]); };
  check(noseOffsetX(img) > noseOffsetX(front) + 5, "  (image: nose tip moves to the viewer's right of the eyes' midpoint)");
  check(std::fabs(h.yawPitchRoll[0] - 20) < 1e-3, "turning to the subject's left gives yaw = +20");

  // Looking up: the face's forward axis swings toward +y (up): a rotation about +x by -20 deg.
  h = solveHeadRotation(rotX(-20 * kDeg), &img);
  std::printf("  look up 20 deg: ypr = (%.3f, %.3f, %.3f)\n", h.yawPitchRoll[0], h.yawPitchRoll[1], h.yawPitchRoll[2]);
  check(img[2 * 30 + 1] - img[2 * 27 + 1] < front[2 * 30 + 1] - front[2 * 27 + 1] - 5,
        "  (image: nose tip moves up relative to the nose bridge)");
  check(std::fabs(h.yawPitchRoll[1] - 20) < 1e-3, "looking up gives pitch = +20");

  // Roll counter-clockwise as seen by the viewer: the subject's left eye corner rises in the image.
  h = solveHeadRotation(rotZ(15 * kDeg), &img);
  std::printf("  roll CCW (viewer) 15 deg: ypr = (%.3f, %.3f, %.3f)\n", h.yawPitchRoll[0], h.yawPitchRoll[1],
              h.yawPitchRoll[2]);
  check(img[2 * 45 + 1] < img[2 * 36 + 1] - 5, "  (image: viewer's-right eye corner is higher)");
  check(std::fabs(h.yawPitchRoll[2] - 15) < 1e-3, "counter-clockwise roll gives roll = +15");

  // Combined pose: the angles must come back exactly through the documented YXZ composition,
  // and the quaternion must encode the same rotation.
  const double y = 30, p = -25, r = 10;
  h = solveHeadRotation(mul(mul(rotY(y * kDeg), rotX(-p * kDeg)), rotZ(r * kDeg)));
  std::printf("  combined (30, -25, 10): ypr = (%.3f, %.3f, %.3f), q = (%.4f, %.4f, %.4f, %.4f)\n", h.yawPitchRoll[0],
              h.yawPitchRoll[1], h.yawPitchRoll[2], h.quaternion[0], h.quaternion[1], h.quaternion[2], h.quaternion[3]);
  check(std::fabs(h.yawPitchRoll[0] - y) < 1e-3 && std::fabs(h.yawPitchRoll[1] - p) < 1e-3 &&
            std::fabs(h.yawPitchRoll[2] - r) < 1e-3,
        "combined pose: R3 = Ry(yaw) Rx(-pitch) Rz(roll) round-trips");
  // Quaternion of Ry(y) Rx(-p) Rz(r) composed by the Hamilton product of the axis quaternions.
  auto qmul = [](const double* a, const double* b, double* c) {  // [x y z w]
    c[0] = a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1];
    c[1] = a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0];
    c[2] = a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3];
    c[3] = a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2];
  };
  const double qy[4] = {0, std::sin(y * kDeg / 2), 0, std::cos(y * kDeg / 2)};
  const double qx[4] = {std::sin(-p * kDeg / 2), 0, 0, std::cos(-p * kDeg / 2)};
  const double qz[4] = {0, 0, std::sin(r * kDeg / 2), std::cos(r * kDeg / 2)};
  double qyx[4], q[4];
  qmul(qy, qx, qyx);
  qmul(qyx, qz, q);
  double err = 0;
  for (int k = 0; k < 4; ++k) err = std::max(err, std::fabs(q[k] - h.quaternion[k]));
  check(err < 1e-5, "combined pose: quaternion [x,y,z,w] matches qY*qX*qZ");
}

void badInputChecks() {
  std::printf("Bad inputs:\n");
  const CameraIntrinsics K = intrinsicsFromImageSize(640, 480);
  std::vector<double> obj = meanFace(), img;
  const double t[3] = {0, 0, 600};
  project(obj, toCv({{1, 0, 0, 0, 1, 0, 0, 0, 1}}), t, K, img);
  PoseCV pose;
  pose.ok = true;
  check(!solveEpnp(obj.data(), img.data(), 5, K, pose) && !pose.ok, "n = 5 rejected");
  check(!solveEpnp(obj.data(), img.data(), 0, K, pose) && !pose.ok, "n = 0 rejected");
  check(!solveEpnp(nullptr, img.data(), 68, K, pose), "null object pointer rejected");
  std::vector<double> o2 = obj;
  o2[10] = std::numeric_limits<double>::quiet_NaN();
  check(!solveEpnp(o2.data(), img.data(), 68, K, pose) && !pose.ok, "NaN object point rejected");
  std::vector<double> i2 = img;
  i2[7] = std::numeric_limits<double>::quiet_NaN();
  check(!solveEpnp(obj.data(), i2.data(), 68, K, pose) && !pose.ok, "NaN image point rejected");
  i2 = img;
  i2[3] = std::numeric_limits<double>::infinity();
  check(!solveEpnp(obj.data(), i2.data(), 68, K, pose), "infinite image point rejected");
  CameraIntrinsics bad = K;
  bad.fx = 0;
  check(!solveEpnp(obj.data(), img.data(), 68, bad, pose), "fx = 0 rejected");
  bad = K;
  bad.fy = -640;
  check(!solveEpnp(obj.data(), img.data(), 68, bad, pose), "fy < 0 rejected");
  bad = K;
  bad.cx = std::numeric_limits<double>::quiet_NaN();
  check(!solveEpnp(obj.data(), img.data(), 68, bad, pose), "NaN principal point rejected");
  std::vector<double> planar = obj;
  for (int i = 0; i < 68; ++i) planar[3 * i + 2] = 0;
  check(!solveEpnp(planar.data(), img.data(), 68, K, pose), "planar object rejected (3-point variant not implemented)");
  check(!toThreeConvention(pose).ok, "failed pose converts to ok = false");
  check(solveEpnp(obj.data(), img.data(), 6, K, pose) && rotationErrorDeg(pose.R, toCv({{1, 0, 0, 0, 1, 0, 0, 0, 1}}).m) < 1e-6,
        "n = 6 (exact data) accepted and correct");
  const CameraIntrinsics K2 = intrinsicsFromImageSize(1280, 720);
  check(K2.fx == 1280 && K2.fy == 1280 && K2.cx == 639.5 && K2.cy == 359.5, "intrinsicsFromImageSize(1280, 720)");
}

void timing() {
  const CameraIntrinsics K = intrinsicsFromImageSize(640, 480);
  const std::vector<double> obj = meanFace();
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  const int kCases = 64, kReps = 50;
  std::vector<std::vector<double>> imgs(kCases);
  for (auto& img : imgs) {
    Mat3 R;
    double t[3];
    randomPose(rng, K, R, t);
    project(obj, R, t, K, img);
    for (double& v : img) v += noise(rng);
  }
  double sink = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int rep = 0; rep < kReps; ++rep)
    for (const auto& img : imgs) {
      PoseCV pose;
      solveEpnp(obj.data(), img.data(), 68, K, pose);
      sink += pose.t[2];
    }
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  std::printf("Timing: %.1f us per solve (n = 68, 1 px noise, %d solves; checksum %.0f)\n", us / (kCases * kReps),
              kCases * kReps, sink);
}

}  // namespace

int main() {
  noiseTable();
  conventionChecks();
  badInputChecks();
  timing();
  std::printf(failures ? "FAILED: %d check(s)\n" : "All checks passed\n", failures);
  return failures ? 1 : 0;
}
