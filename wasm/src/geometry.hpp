// 2D similarity transforms between landmark shapes (used to normalise SDM regression).
#pragma once
#include <cmath>
#include "image.hpp"

namespace aumotion {

// p' = [a -b; b a] p + [tx ty]: rotation + uniform scale + translation.
struct Similarity {
  float a = 1, b = 0, tx = 0, ty = 0;
  Point2 apply(Point2 p) const { return {a * p.x - b * p.y + tx, b * p.x + a * p.y + ty}; }
  // Rotate/scale only (for displacement vectors).
  Point2 applyLinear(Point2 p) const { return {a * p.x - b * p.y, b * p.x + a * p.y}; }
  float scale() const { return std::sqrt(a * a + b * b); }
  Similarity inverse() const {
    float d = a * a + b * b;
    Similarity s;
    s.a = a / d;
    s.b = -b / d;
    s.tx = -(s.a * tx - s.b * ty);
    s.ty = -(s.b * tx + s.a * ty);
    return s;
  }
};

// Least-squares similarity mapping `from` onto `to` (Umeyama without reflection).
inline Similarity fitSimilarity(const Point2* from, const Point2* to, int n) {
  double mfx = 0, mfy = 0, mtx = 0, mty = 0;
  for (int i = 0; i < n; ++i) {
    mfx += from[i].x; mfy += from[i].y; mtx += to[i].x; mty += to[i].y;
  }
  mfx /= n; mfy /= n; mtx /= n; mty /= n;
  double sxx = 0, sab = 0, sba = 0;
  for (int i = 0; i < n; ++i) {
    double fx = from[i].x - mfx, fy = from[i].y - mfy;
    double tx = to[i].x - mtx, ty = to[i].y - mty;
    sxx += fx * fx + fy * fy;
    sab += fx * tx + fy * ty;
    sba += fx * ty - fy * tx;
  }
  Similarity s;
  if (sxx <= 1e-12) return s;
  s.a = float(sab / sxx);
  s.b = float(sba / sxx);
  s.tx = float(mtx - (s.a * mfx - s.b * mfy));
  s.ty = float(mty - (s.b * mfx + s.a * mfy));
  return s;
}

}  // namespace aumotion
