// EPnP head-pose solver; see epnp.hpp for the conventions. Everything lives on the stack: the
// 2n x 12 matrix M of the paper is never stored, its 12 x 12 normal matrix M^T M is accumulated
// row by row, and per-point quantities (barycentric alphas, camera points) are recomputed on the
// fly, so the cost is O(n) with no allocation for any n.
#include "epnp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace aumotion {

const float kMeanFace3d[68 * 3] =
#include "mean_face3d.inc"
    ;

CameraIntrinsics intrinsicsFromImageSize(int width, int height) {
  const double f = double(std::max(width, height));
  return CameraIntrinsics{f, f, 0.5 * (width - 1), 0.5 * (height - 1)};
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kPairs[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

// ---------------------------------------------------------------------------------------------
// Small dense linear algebra (row-major, sizes known to be tiny).
// ---------------------------------------------------------------------------------------------

// One Jacobi rotation A <- P^T A P zeroing A[p][q] (A symmetric, kept full); V accumulates the
// rotations (eigenvectors). Only rows/columns p and q change, and symmetry halves the work.
void jacobiRotate(double* A, double* V, int n, int p, int q) {
  const double apq = A[p * n + q];
  const double theta = (A[q * n + q] - A[p * n + p]) / (2.0 * apq);
  // Smaller root of t^2 + 2 theta t - 1 = 0: rotation angle below 45 degrees, for stability.
  const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
  const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
  for (int k = 0; k < n; ++k) {
    if (k == p || k == q) continue;
    const double akp = A[k * n + p], akq = A[k * n + q];
    A[k * n + p] = A[p * n + k] = c * akp - s * akq;
    A[k * n + q] = A[q * n + k] = s * akp + c * akq;
  }
  A[p * n + p] -= t * apq;  // closed forms of c^2 app - 2cs apq + s^2 aqq etc.
  A[q * n + q] += t * apq;
  A[p * n + q] = A[q * n + p] = 0.0;
  for (int k = 0; k < n; ++k) {
    const double vkp = V[k * n + p], vkq = V[k * n + q];
    V[k * n + p] = c * vkp - s * vkq;
    V[k * n + q] = s * vkp + c * vkq;
  }
}

// Cyclic Jacobi eigen-decomposition of a symmetric n x n matrix (n <= 12; A is destroyed).
// Jacobi is slower than QR iterations but simple and accurate to full precision even for the
// tiny eigenvalues of M^T M whose eigenvectors EPnP needs. Eigenvalues ascending in w,
// eigenvectors in the columns of V.
void symmetricEigen(double* A, int n, double* w, double* V) {
  for (int i = 0; i < n * n; ++i) V[i] = 0.0;
  for (int i = 0; i < n; ++i) V[i * n + i] = 1.0;
  double scale = 0.0;
  for (int i = 0; i < n * n; ++i) scale += A[i] * A[i];
  for (int sweep = 0; sweep < 60; ++sweep) {
    double off = 0.0;
    for (int p = 0; p < n; ++p)
      for (int q = p + 1; q < n; ++q) off += A[p * n + q] * A[p * n + q];
    if (off <= 1e-32 * scale) break;
    for (int p = 0; p < n; ++p)
      for (int q = p + 1; q < n; ++q) {
        const double apq = std::fabs(A[p * n + q]);
        if (apq == 0.0) continue;
        // An element below the rounding of both diagonal entries cannot change them: drop it
        // instead of rotating (after a few sweeps, so that early large elements are not lost).
        if (sweep > 3 && std::fabs(A[p * n + p]) + apq * 1e2 == std::fabs(A[p * n + p]) &&
            std::fabs(A[q * n + q]) + apq * 1e2 == std::fabs(A[q * n + q])) {
          A[p * n + q] = A[q * n + p] = 0.0;
          continue;
        }
        jacobiRotate(A, V, n, p, q);
      }
  }
  for (int i = 0; i < n; ++i) w[i] = A[i * n + i];
  for (int i = 0; i < n; ++i) {  // selection sort, moving eigenvector columns along
    int best = i;
    for (int j = i + 1; j < n; ++j)
      if (w[j] < w[best]) best = j;
    if (best == i) continue;
    std::swap(w[i], w[best]);
    for (int k = 0; k < n; ++k) std::swap(V[k * n + i], V[k * n + best]);
  }
}

// min ||A x - b|| for an m x k matrix (k <= m <= 6) by Householder QR; A and b are overwritten.
// QR rather than normal equations: the beta systems are small but can be ill-conditioned.
bool leastSquares(double* A, double* b, int m, int k, double* x) {
  double maxDiag = 0.0;
  for (int j = 0; j < k; ++j) {
    double norm = 0.0;
    for (int i = j; i < m; ++i) norm += A[i * k + j] * A[i * k + j];
    norm = std::sqrt(norm);
    if (norm == 0.0) return false;
    const double alpha = A[j * k + j] > 0 ? -norm : norm;
    double v[6];
    for (int i = j; i < m; ++i) v[i] = A[i * k + j];
    v[j] -= alpha;
    double vv = 0.0;
    for (int i = j; i < m; ++i) vv += v[i] * v[i];
    for (int c = j; c < k; ++c) {  // H = I - 2 v v^T / v^T v applied to the remaining columns
      double d = 0.0;
      for (int i = j; i < m; ++i) d += v[i] * A[i * k + c];
      d *= 2.0 / vv;
      for (int i = j; i < m; ++i) A[i * k + c] -= d * v[i];
    }
    double d = 0.0;
    for (int i = j; i < m; ++i) d += v[i] * b[i];
    d *= 2.0 / vv;
    for (int i = j; i < m; ++i) b[i] -= d * v[i];
    maxDiag = std::max(maxDiag, std::fabs(A[j * k + j]));
  }
  for (int j = k - 1; j >= 0; --j) {  // back substitution with R
    const double r = A[j * k + j];
    if (std::fabs(r) <= 1e-12 * maxDiag) return false;
    double s = b[j];
    for (int c = j + 1; c < k; ++c) s -= A[j * k + c] * x[c];
    x[j] = s / r;
  }
  return true;
}

// Solve the symmetric positive definite system A x = b (n <= 6) by Cholesky; x overwrites b.
bool solveSpd(double* A, double* b, int n) {
  for (int j = 0; j < n; ++j) {
    double d = A[j * n + j];
    for (int k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    A[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double s = A[i * n + j];
      for (int k = 0; k < j; ++k) s -= A[i * n + k] * A[j * n + k];
      A[i * n + j] = s / d;
    }
  }
  for (int i = 0; i < n; ++i) {  // L y = b
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= A[i * n + k] * b[k];
    b[i] = s / A[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {  // L^T x = y
    double s = b[i];
    for (int k = i + 1; k < n; ++k) s -= A[k * n + i] * b[k];
    b[i] = s / A[i * n + i];
  }
  return true;
}

// Unit quaternion (w, x, y, z) -> row-major rotation matrix.
void quatToMatrix(const double q[4], double R[9]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - w * z);     R[2] = 2 * (x * z + w * y);
  R[3] = 2 * (x * y + w * z);     R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - w * x);
  R[6] = 2 * (x * z - w * y);     R[7] = 2 * (y * z + w * x);     R[8] = 1 - 2 * (x * x + y * y);
}

// Rotation matrix of the axis-angle vector w (Rodrigues' formula).
void expRotation(const double w[3], double R[9]) {
  const double th = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  // sin(th)/th and (1-cos(th))/th^2 with their Taylor limits near zero.
  const double a = th < 1e-8 ? 1.0 - th * th / 6.0 : std::sin(th) / th;
  const double b = th < 1e-8 ? 0.5 - th * th / 24.0 : (1.0 - std::cos(th)) / (th * th);
  const double x = w[0], y = w[1], z = w[2];
  R[0] = 1 - b * (y * y + z * z); R[1] = -a * z + b * x * y;     R[2] = a * y + b * x * z;
  R[3] = a * z + b * x * y;       R[4] = 1 - b * (x * x + z * z); R[5] = -a * x + b * y * z;
  R[6] = -a * y + b * x * z;      R[7] = a * x + b * y * z;       R[8] = 1 - b * (x * x + y * y);
}

void matMul3(const double A[9], const double B[9], double C[9]) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      C[i * 3 + j] = A[i * 3] * B[j] + A[i * 3 + 1] * B[3 + j] + A[i * 3 + 2] * B[6 + j];
}

// ---------------------------------------------------------------------------------------------
// EPnP.
// ---------------------------------------------------------------------------------------------

struct Problem {
  const double* obj;
  const double* img;
  int n;
  CameraIntrinsics K;
  double c0[3];     // centroid = first control point
  double axis[9];   // rows: unit principal axes of the object points
  double sigma[3];  // RMS extent along each axis: control point k = c0 + sigma_k * axis_k
  double cw[4][3];  // world (object) control points
};

// Control points from the centroid and the PCA of the object points (the paper's choice: it
// conditions the barycentric system well). Fails for a (near-)planar or degenerate object.
bool chooseControlPoints(Problem& P) {
  double c[3] = {0, 0, 0};
  for (int i = 0; i < P.n; ++i)
    for (int k = 0; k < 3; ++k) c[k] += P.obj[3 * i + k];
  for (int k = 0; k < 3; ++k) P.c0[k] = c[k] / P.n;
  double cov[9] = {0};
  for (int i = 0; i < P.n; ++i) {
    const double d[3] = {P.obj[3 * i] - P.c0[0], P.obj[3 * i + 1] - P.c0[1], P.obj[3 * i + 2] - P.c0[2]};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) cov[a * 3 + b] += d[a] * d[b] / P.n;
  }
  double w[3], V[9];
  symmetricEigen(cov, 3, w, V);
  if (!(w[2] > 0.0) || w[0] < 1e-6 * w[2]) return false;  // planar: needs the 3-point variant
  for (int k = 0; k < 3; ++k) {
    P.sigma[k] = std::sqrt(w[k]);
    for (int a = 0; a < 3; ++a) {
      P.axis[k * 3 + a] = V[a * 3 + k];
      P.cw[k + 1][a] = P.c0[a] + P.sigma[k] * V[a * 3 + k];
    }
  }
  for (int a = 0; a < 3; ++a) P.cw[0][a] = P.c0[a];
  return true;
}

// Barycentric coordinates of object point i w.r.t. the control points (sum to 1). Closed form
// because the control points lie on orthogonal axes through the centroid.
void alphasOf(const Problem& P, int i, double a[4]) {
  const double* p = P.obj + 3 * i;
  const double d[3] = {p[0] - P.c0[0], p[1] - P.c0[1], p[2] - P.c0[2]};
  double s = 0.0;
  for (int k = 0; k < 3; ++k) {
    a[k + 1] = (P.axis[3 * k] * d[0] + P.axis[3 * k + 1] * d[1] + P.axis[3 * k + 2] * d[2]) / P.sigma[k];
    s += a[k + 1];
  }
  a[0] = 1.0 - s;
}

// M^T M of the paper's 2n x 12 system M x = 0 (x = the 4 camera control points), accumulated row
// by row. Image points are normalised by K first (u' = (u-cx)/fx), which is the paper's system
// divided by fx/fy row-wise: better conditioned, same solution for exact data.
void buildMtM(const Problem& P, double MtM[144]) {
  for (int i = 0; i < 144; ++i) MtM[i] = 0.0;
  for (int i = 0; i < P.n; ++i) {
    double a[4];
    alphasOf(P, i, a);
    const double u = (P.img[2 * i] - P.K.cx) / P.K.fx, v = (P.img[2 * i + 1] - P.K.cy) / P.K.fy;
    double r1[12], r2[12];
    for (int j = 0; j < 4; ++j) {
      r1[3 * j] = a[j], r1[3 * j + 1] = 0.0, r1[3 * j + 2] = -a[j] * u;
      r2[3 * j] = 0.0, r2[3 * j + 1] = a[j], r2[3 * j + 2] = -a[j] * v;
    }
    for (int r = 0; r < 12; ++r)
      for (int c = r; c < 12; ++c) MtM[r * 12 + c] += r1[r] * r1[c] + r2[r] * r2[c];
  }
  for (int r = 0; r < 12; ++r)
    for (int c = 0; c < r; ++c) MtM[r * 12 + c] = MtM[c * 12 + r];
}

// The paper's 6 x 10 matrix L: row p gives ||cc_i - cc_j||^2 (pair p) as a linear function of
// b = [b11 b12 b22 b13 b23 b33 b14 b24 b34 b44], b_kl = beta_k beta_l, for x = sum beta_k v_k.
void buildL(const double nv[4][12], double L[60]) {
  for (int p = 0; p < 6; ++p) {
    double dv[4][3];
    for (int k = 0; k < 4; ++k)
      for (int a = 0; a < 3; ++a) dv[k][a] = nv[k][3 * kPairs[p][0] + a] - nv[k][3 * kPairs[p][1] + a];
    auto dot = [&](int k, int l) { return dv[k][0] * dv[l][0] + dv[k][1] * dv[l][1] + dv[k][2] * dv[l][2]; };
    double* row = L + 10 * p;
    row[0] = dot(0, 0), row[1] = 2 * dot(0, 1), row[2] = dot(1, 1);
    row[3] = 2 * dot(0, 2), row[4] = 2 * dot(1, 2), row[5] = dot(2, 2);
    row[6] = 2 * dot(0, 3), row[7] = 2 * dot(1, 3), row[8] = 2 * dot(2, 3), row[9] = dot(3, 3);
  }
}

// Squared distances between the world control points (preserved by the rigid motion).
void buildRho(const Problem& P, double rho[6]) {
  for (int p = 0; p < 6; ++p) {
    const double* a = P.cw[kPairs[p][0]];
    const double* b = P.cw[kPairs[p][1]];
    rho[p] = (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]);
  }
}

// Solve L[:, cols] b = rho in the least-squares sense for the chosen subset of columns.
bool solveLinearised(const double L[60], const double rho[6], const int* cols, int k, double* b) {
  double A[36], r[6];
  for (int p = 0; p < 6; ++p) {
    for (int j = 0; j < k; ++j) A[p * k + j] = L[10 * p + cols[j]];
    r[p] = rho[p];
  }
  return leastSquares(A, r, 6, k, b);
}

double signOf(double v) { return v < 0 ? -1.0 : 1.0; }

// N = 1: x = beta v1; beta from the paper's closed form matching the control-point distances.
void betasN1(const double nv[4][12], const Problem& P, double betas[4]) {
  double num = 0.0, den = 0.0;
  for (const auto& pr : kPairs) {
    double dc = 0.0, dw = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double c = nv[0][3 * pr[0] + a] - nv[0][3 * pr[1] + a];
      const double w = P.cw[pr[0]][a] - P.cw[pr[1]][a];
      dc += c * c, dw += w * w;
    }
    num += std::sqrt(dc * dw), den += dc;
  }
  betas[0] = den > 0 ? num / den : 0.0;
  betas[1] = betas[2] = betas[3] = 0.0;
}

// N = 2: linear in (b11, b12, b22); signs of beta2 from b12 (the global sign is fixed later).
bool betasN2(const double L[60], const double rho[6], double betas[4]) {
  static const int cols[3] = {0, 1, 2};
  double b[3];
  if (!solveLinearised(L, rho, cols, 3, b)) return false;
  betas[0] = std::sqrt(std::max(b[0], 0.0));
  betas[1] = signOf(b[1]) * std::sqrt(std::max(b[2], 0.0));
  betas[2] = betas[3] = 0.0;
  return true;
}

// N = 3: linear in the six products (b11, b12, b22, b13, b23, b33), a square 6 x 6 system.
bool betasN3(const double L[60], const double rho[6], double betas[4]) {
  static const int cols[6] = {0, 1, 2, 3, 4, 5};
  double b[6];
  if (!solveLinearised(L, rho, cols, 6, b)) return false;
  betas[0] = std::sqrt(std::max(b[0], 0.0));
  betas[1] = signOf(b[1]) * std::sqrt(std::max(b[2], 0.0));
  betas[2] = signOf(b[3]) * std::sqrt(std::max(b[5], 0.0));
  betas[3] = 0.0;
  return true;
}

// Gauss-Newton on sum_p (L_p b(beta) - rho_p)^2 over all four betas (the paper's refinement;
// like OpenCV we refine all four so that any start can absorb noise in the null space).
void refineBetas(const double L[60], const double rho[6], double beta[4]) {
  for (int iter = 0; iter < 5; ++iter) {
    double J[24], r[6];
    for (int p = 0; p < 6; ++p) {
      const double* l = L + 10 * p;
      const double b1 = beta[0], b2 = beta[1], b3 = beta[2], b4 = beta[3];
      J[p * 4 + 0] = 2 * l[0] * b1 + l[1] * b2 + l[3] * b3 + l[6] * b4;
      J[p * 4 + 1] = l[1] * b1 + 2 * l[2] * b2 + l[4] * b3 + l[7] * b4;
      J[p * 4 + 2] = l[3] * b1 + l[4] * b2 + 2 * l[5] * b3 + l[8] * b4;
      J[p * 4 + 3] = l[6] * b1 + l[7] * b2 + l[8] * b3 + 2 * l[9] * b4;
      const double Lb = l[0] * b1 * b1 + l[1] * b1 * b2 + l[2] * b2 * b2 + l[3] * b1 * b3 +
                        l[4] * b2 * b3 + l[5] * b3 * b3 + l[6] * b1 * b4 + l[7] * b2 * b4 +
                        l[8] * b3 * b4 + l[9] * b4 * b4;
      r[p] = rho[p] - Lb;
    }
    double d[4];
    if (!leastSquares(J, r, 6, 4, d)) return;  // keep the current betas
    for (int k = 0; k < 4; ++k) beta[k] += d[k];
  }
}

// Camera point i = sum_j alpha_ij cc_j.
void cameraPoint(const Problem& P, const double cc[12], int i, double pc[3]) {
  double a[4];
  alphasOf(P, i, a);
  for (int k = 0; k < 3; ++k) pc[k] = a[0] * cc[k] + a[1] * cc[3 + k] + a[2] * cc[6 + k] + a[3] * cc[9 + k];
}

// Absolute orientation (Horn 1987, unit quaternions): the rotation maximising sum b_i . R a_i is
// the top eigenvector of a 4 x 4 symmetric matrix; it is always a proper rotation (det = +1).
void absoluteOrientation(const Problem& P, const double cc[12], double R[9], double t[3]) {
  double mc[3] = {0, 0, 0}, S[9] = {0};
  for (int i = 0; i < P.n; ++i) {
    double pc[3];
    cameraPoint(P, cc, i, pc);
    const double* pw = P.obj + 3 * i;
    for (int a = 0; a < 3; ++a) {
      mc[a] += pc[a] / P.n;
      for (int b = 0; b < 3; ++b) S[a * 3 + b] += (pw[a] - P.c0[a]) * pc[b];
    }
  }
  // The world points are centred exactly (c0 is their centroid), so sum (pw - c0) mc^T = 0 and
  // S is already the centred cross-covariance.
  const double Sxx = S[0], Sxy = S[1], Sxz = S[2], Syx = S[3], Syy = S[4], Syz = S[5];
  const double Szx = S[6], Szy = S[7], Szz = S[8];
  double N[16] = {Sxx + Syy + Szz, Syz - Szy,       Szx - Sxz,        Sxy - Syx,
                  Syz - Szy,       Sxx - Syy - Szz, Sxy + Syx,        Szx + Sxz,
                  Szx - Sxz,       Sxy + Syx,       -Sxx + Syy - Szz, Syz + Szy,
                  Sxy - Syx,       Szx + Sxz,       Syz + Szy,        -Sxx - Syy + Szz};
  double w[4], V[16];
  symmetricEigen(N, 4, w, V);
  double q[4] = {V[3], V[7], V[11], V[15]};  // eigenvector of the largest eigenvalue
  const double qn = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= qn;
  quatToMatrix(q, R);
  for (int a = 0; a < 3; ++a)
    t[a] = mc[a] - (R[a * 3] * P.c0[0] + R[a * 3 + 1] * P.c0[1] + R[a * 3 + 2] * P.c0[2]);
}

// RMS reprojection error in pixels; +inf if any point is not in front of the camera.
double reprojectionRms(const Problem& P, const double R[9], const double t[3]) {
  double sum = 0.0;
  for (int i = 0; i < P.n; ++i) {
    const double* p = P.obj + 3 * i;
    double c[3];
    for (int a = 0; a < 3; ++a) c[a] = R[a * 3] * p[0] + R[a * 3 + 1] * p[1] + R[a * 3 + 2] * p[2] + t[a];
    if (!(c[2] > 1e-9)) return kInf;
    const double du = P.K.fx * c[0] / c[2] + P.K.cx - P.img[2 * i];
    const double dv = P.K.fy * c[1] / c[2] + P.K.cy - P.img[2 * i + 1];
    sum += du * du + dv * dv;
  }
  return std::sqrt(sum / P.n);
}

// Betas -> camera control points -> pose, with the sign chosen so the points have positive depth
// (x and -x both solve M x = 0).
double poseFromBetas(const Problem& P, const double nv[4][12], const double beta[4], double R[9], double t[3]) {
  double cc[12];
  for (int j = 0; j < 12; ++j) cc[j] = beta[0] * nv[0][j] + beta[1] * nv[1][j] + beta[2] * nv[2][j] + beta[3] * nv[3][j];
  double depth = 0.0;
  for (int i = 0; i < P.n; ++i) {
    double pc[3];
    cameraPoint(P, cc, i, pc);
    depth += pc[2];
  }
  if (depth < 0)
    for (double& v : cc) v = -v;
  absoluteOrientation(P, cc, R, t);
  return reprojectionRms(P, R, t);
}

// Accumulates J^T J and J^T r of the pixel residuals for the update R <- Exp(w) R, t <- t + dt.
// Returns the sum of squared residuals (inf if a point is behind the camera).
double normalEquations(const Problem& P, const double R[9], const double t[3], double H[36], double g[6]) {
  for (int i = 0; i < 36; ++i) H[i] = 0.0;
  for (int i = 0; i < 6; ++i) g[i] = 0.0;
  double cost = 0.0;
  for (int i = 0; i < P.n; ++i) {
    const double* p = P.obj + 3 * i;
    double a[3], c[3];  // a = R p (rotated point), c = a + t (camera point)
    for (int k = 0; k < 3; ++k) a[k] = R[k * 3] * p[0] + R[k * 3 + 1] * p[1] + R[k * 3 + 2] * p[2], c[k] = a[k] + t[k];
    if (!(c[2] > 1e-9)) return kInf;
    const double iz = 1.0 / c[2];
    const double r[2] = {P.K.fx * c[0] * iz + P.K.cx - P.img[2 * i], P.K.fy * c[1] * iz + P.K.cy - P.img[2 * i + 1]};
    cost += r[0] * r[0] + r[1] * r[1];
    // d(pixel)/d(camera point), then chain with dc/dw = -[a]x and dc/dt = I.
    const double du[3] = {P.K.fx * iz, 0.0, -P.K.fx * c[0] * iz * iz};
    const double dv[3] = {0.0, P.K.fy * iz, -P.K.fy * c[1] * iz * iz};
    const double* d[2] = {du, dv};
    for (int row = 0; row < 2; ++row) {
      const double* e = d[row];
      const double J[6] = {e[1] * -a[2] + e[2] * a[1], e[0] * a[2] + e[2] * -a[0], e[0] * -a[1] + e[1] * a[0],
                           e[0], e[1], e[2]};
      for (int x = 0; x < 6; ++x) {
        g[x] += J[x] * r[row];
        for (int y = x; y < 6; ++y) H[x * 6 + y] += J[x] * J[y];  // upper triangle
      }
    }
  }
  for (int x = 0; x < 6; ++x)
    for (int y = 0; y < x; ++y) H[x * 6 + y] = H[y * 6 + x];
  return cost;
}

// Levenberg-Marquardt on the 6-DoF pose: EPnP minimises an algebraic error, this makes the result
// the maximum-likelihood pose under isotropic pixel noise. A few iterations suffice from EPnP.
void refinePose(const Problem& P, double R[9], double t[3]) {
  double lambda = 1e-3;
  for (int iter = 0; iter < 10; ++iter) {
    double H[36], g[6];
    const double cost = normalEquations(P, R, t, H, g);
    if (!(cost < kInf)) return;
    for (int tries = 0; tries < 6; ++tries) {
      double A[36], d[6];
      for (int k = 0; k < 36; ++k) A[k] = H[k];
      for (int k = 0; k < 6; ++k) A[k * 7] *= 1.0 + lambda, d[k] = -g[k];
      if (!solveSpd(A, d, 6)) { lambda *= 10; continue; }
      double dR[9], Rn[9], tn[3];
      expRotation(d, dR);
      matMul3(dR, R, Rn);
      for (int k = 0; k < 3; ++k) tn[k] = t[k] + d[3 + k];
      const double rms = reprojectionRms(P, Rn, tn);
      const double newCost = rms * rms * P.n;
      if (newCost < cost) {
        std::copy(Rn, Rn + 9, R);
        std::copy(tn, tn + 3, t);
        lambda = std::max(lambda * 0.1, 1e-9);
        // Converged once the cost stalls (noisy data) or the rotation step is negligible
        // (~1e-6 degrees; exact data, where the relative decrease stays large).
        const double step = std::fabs(d[0]) + std::fabs(d[1]) + std::fabs(d[2]);
        if (cost - newCost < 1e-8 * cost || step < 1e-8) return;
        break;
      }
      lambda *= 10;
      if (tries == 5) return;  // no decrease: at the minimum
    }
  }
}

bool validInput(const double* obj, const double* img, int n, const CameraIntrinsics& K) {
  if (obj == nullptr || img == nullptr || n < 6) return false;
  if (!(std::isfinite(K.fx) && std::isfinite(K.fy) && K.fx > 0 && K.fy > 0)) return false;
  if (!(std::isfinite(K.cx) && std::isfinite(K.cy))) return false;
  for (int i = 0; i < 3 * n; ++i)
    if (!std::isfinite(obj[i])) return false;
  for (int i = 0; i < 2 * n; ++i)
    if (!std::isfinite(img[i])) return false;
  return true;
}

}  // namespace

bool solveEpnp(const double* object3d, const double* image2d, int n, const CameraIntrinsics& K, PoseCV& out) {
  out.ok = false;
  out.reprojRms = kInf;
  for (int i = 0; i < 9; ++i) out.R[i] = (i % 4 == 0) ? 1.0 : 0.0;
  out.t[0] = out.t[1] = out.t[2] = 0.0;
  if (!validInput(object3d, image2d, n, K)) return false;
  Problem P;
  P.obj = object3d, P.img = image2d, P.n = n, P.K = K;
  if (!chooseControlPoints(P)) return false;

  double MtM[144], w[12], V[144];
  buildMtM(P, MtM);
  symmetricEigen(MtM, 12, w, V);
  double nv[4][12];  // null-space basis: eigenvectors of the 4 smallest eigenvalues
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 12; ++j) nv[k][j] = V[j * 12 + k];
  double L[60], rho[6];
  buildL(nv, L);
  buildRho(P, rho);

  // Candidates for N = 1, 2, 3 null vectors, each Gauss-Newton refined; keep the best.
  double best = kInf;
  for (int N = 1; N <= 3; ++N) {
    double beta[4] = {0, 0, 0, 0};
    if (N == 1) betasN1(nv, P, beta);
    if (N == 2 && !betasN2(L, rho, beta)) continue;
    if (N == 3 && !betasN3(L, rho, beta)) continue;
    refineBetas(L, rho, beta);
    double R[9], t[3];
    const double err = poseFromBetas(P, nv, beta, R, t);
    if (err < best) {
      best = err;
      std::copy(R, R + 9, out.R);
      std::copy(t, t + 3, out.t);
    }
  }
  if (!(best < kInf)) return false;
  refinePose(P, out.R, out.t);
  out.reprojRms = reprojectionRms(P, out.R, out.t);
  out.ok = out.reprojRms < kInf;
  return out.ok;
}

namespace {

// Rotation matrix -> unit quaternion [x, y, z, w] with w >= 0 (Shepperd: pivot on the largest
// diagonal combination for accuracy).
void matrixToQuat(const double R[9], double q[4]) {
  const double tr = R[0] + R[4] + R[8];
  if (tr > 0) {
    const double s = 2.0 * std::sqrt(1.0 + tr);
    q[3] = 0.25 * s, q[0] = (R[7] - R[5]) / s, q[1] = (R[2] - R[6]) / s, q[2] = (R[3] - R[1]) / s;
  } else if (R[0] > R[4] && R[0] > R[8]) {
    const double s = 2.0 * std::sqrt(1.0 + R[0] - R[4] - R[8]);
    q[3] = (R[7] - R[5]) / s, q[0] = 0.25 * s, q[1] = (R[1] + R[3]) / s, q[2] = (R[2] + R[6]) / s;
  } else if (R[4] > R[8]) {
    const double s = 2.0 * std::sqrt(1.0 + R[4] - R[0] - R[8]);
    q[3] = (R[2] - R[6]) / s, q[0] = (R[1] + R[3]) / s, q[1] = 0.25 * s, q[2] = (R[5] + R[7]) / s;
  } else {
    const double s = 2.0 * std::sqrt(1.0 + R[8] - R[0] - R[4]);
    q[3] = (R[3] - R[1]) / s, q[0] = (R[2] + R[6]) / s, q[1] = (R[5] + R[7]) / s, q[2] = 0.25 * s;
  }
  const double sgn = q[3] < 0 ? -1.0 : 1.0;
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int k = 0; k < 4; ++k) q[k] *= sgn / norm;
}

// R3 = Ry(yaw) Rx(tx) Rz(roll)  =>  R3[1][2] = -sin(tx), R3[0][2]/R3[2][2] = tan(yaw),
// R3[1][0]/R3[1][1] = tan(roll). Pitch is reported as -tx (positive = looking up).
void matrixToYawPitchRoll(const double R[9], double ypr[3]) {
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  const double s = std::max(-1.0, std::min(1.0, -R[5]));
  double yaw, roll;
  if (std::fabs(s) < 0.9999999) {
    yaw = std::atan2(R[2], R[8]);
    roll = std::atan2(R[3], R[4]);
  } else {  // gimbal lock (looking straight up/down): put everything into yaw
    yaw = std::atan2(-R[6], R[0]);
    roll = 0.0;
  }
  ypr[0] = yaw * kDeg;
  ypr[1] = -std::asin(s) * kDeg;
  ypr[2] = roll * kDeg;
}

}  // namespace

HeadPose toThreeConvention(const PoseCV& pose) {
  HeadPose h{};
  h.quaternion[3] = 1.0f;
  h.reprojRms = float(pose.reprojRms);
  h.ok = pose.ok;
  if (!pose.ok) return h;
  // R3 = C R, t3 = C t with C = diag(1,-1,-1): negate the y and z rows.
  double R3[9];
  for (int j = 0; j < 3; ++j) R3[j] = pose.R[j], R3[3 + j] = -pose.R[3 + j], R3[6 + j] = -pose.R[6 + j];
  double q[4], ypr[3];
  matrixToQuat(R3, q);
  matrixToYawPitchRoll(R3, ypr);
  for (int k = 0; k < 4; ++k) h.quaternion[k] = float(q[k]);
  for (int k = 0; k < 3; ++k) h.yawPitchRoll[k] = float(ypr[k]);
  h.translation[0] = float(pose.t[0]);
  h.translation[1] = float(-pose.t[1]);
  h.translation[2] = float(-pose.t[2]);
  return h;
}

}  // namespace aumotion
