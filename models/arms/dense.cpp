#include "models/arms/dense.h"

#include <algorithm>
#include <cmath>

namespace dia::models::dense {

bool cholesky(double* A, int n) {
  for (int j = 0; j < n; ++j) {
    double s = A[j * n + j];
    for (int k = 0; k < j; ++k) s -= A[j * n + k] * A[j * n + k];
    if (!(s > 0)) return false;
    const double ljj = std::sqrt(s);
    A[j * n + j] = ljj;
    for (int i = j + 1; i < n; ++i) {
      double t = A[i * n + j];
      for (int k = 0; k < j; ++k) t -= A[i * n + k] * A[j * n + k];
      A[i * n + j] = t / ljj;
    }
  }
  return true;
}

void cholesky_solve(const double* L, int n, double* B, int nrhs) {
  for (int c = 0; c < nrhs; ++c) {
    for (int i = 0; i < n; ++i) {  // L y = b
      double s = B[i * nrhs + c];
      for (int k = 0; k < i; ++k) s -= L[i * n + k] * B[k * nrhs + c];
      B[i * nrhs + c] = s / L[i * n + i];
    }
    for (int i = n - 1; i >= 0; --i) {  // L^T x = y
      double s = B[i * nrhs + c];
      for (int k = i + 1; k < n; ++k) s -= L[k * n + i] * B[k * nrhs + c];
      B[i * nrhs + c] = s / L[i * n + i];
    }
  }
}

void symmetric_eigen3(const double* A, double* w, double* V) {
  double a[9];
  std::copy(A, A + 9, a);
  for (int i = 0; i < 9; ++i) V[i] = (i % 4 == 0) ? 1.0 : 0.0;
  for (int sweep = 0; sweep < 50; ++sweep) {
    const double off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
    if (off < 1e-30) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        const double apq = a[p * 3 + q];
        if (std::fabs(apq) < 1e-300) continue;
        const double theta = (a[q * 3 + q] - a[p * 3 + p]) / (2 * apq);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 3; ++k) {  // a <- a J (columns p, q)
          const double akp = a[k * 3 + p], akq = a[k * 3 + q];
          a[k * 3 + p] = c * akp - s * akq;
          a[k * 3 + q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {  // a <- J^T a (rows p, q)
          const double apk = a[p * 3 + k], aqk = a[q * 3 + k];
          a[p * 3 + k] = c * apk - s * aqk;
          a[q * 3 + k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {  // V <- V J
          const double vkp = V[k * 3 + p], vkq = V[k * 3 + q];
          V[k * 3 + p] = c * vkp - s * vkq;
          V[k * 3 + q] = s * vkp + c * vkq;
        }
      }
  }
  for (int i = 0; i < 3; ++i) w[i] = a[i * 4];
}

void pinv_sym3(const double* A, double threshold, double* out) {
  double w[3], V[9];
  symmetric_eigen3(A, w, V);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k)
        if (w[k] >= threshold) s += V[i * 3 + k] * V[j * 3 + k] / w[k];
      out[i * 3 + j] = s;
    }
}

std::array<double, 9> rotation_from_axis_angle(const double* v) {
  const double th = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (th < 1e-15) return {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const double x = v[0] / th, y = v[1] / th, z = v[2] / th;
  const double c = std::cos(th), s = std::sin(th), C = 1 - c;
  return {c + x * x * C,     x * y * C - z * s, x * z * C + y * s,
          y * x * C + z * s, c + y * y * C,     y * z * C - x * s,
          z * x * C - y * s, z * y * C + x * s, c + z * z * C};
}

std::array<double, 3> axis_angle_from_rotation(const double* R) {
  // Through the unit quaternion (Shepperd's method: divide by the largest of its four
  // components), then angle = 2 atan2(|v|, w) with w >= 0: accurate at 0 and near pi alike.
  const double tr = R[0] + R[4] + R[8];
  double w, x, y, z;
  if (tr >= R[0] && tr >= R[4] && tr >= R[8]) {
    const double s = 2 * std::sqrt(1 + tr);
    w = s / 4, x = (R[7] - R[5]) / s, y = (R[2] - R[6]) / s, z = (R[3] - R[1]) / s;
  } else if (R[0] >= R[4] && R[0] >= R[8]) {
    const double s = 2 * std::sqrt(1 + R[0] - R[4] - R[8]);
    w = (R[7] - R[5]) / s, x = s / 4, y = (R[1] + R[3]) / s, z = (R[2] + R[6]) / s;
  } else if (R[4] >= R[8]) {
    const double s = 2 * std::sqrt(1 + R[4] - R[0] - R[8]);
    w = (R[2] - R[6]) / s, x = (R[1] + R[3]) / s, y = s / 4, z = (R[5] + R[7]) / s;
  } else {
    const double s = 2 * std::sqrt(1 + R[8] - R[0] - R[4]);
    w = (R[3] - R[1]) / s, x = (R[2] + R[6]) / s, y = (R[5] + R[7]) / s, z = s / 4;
  }
  if (w < 0) w = -w, x = -x, y = -y, z = -z;
  const double vn = std::sqrt(x * x + y * y + z * z);
  if (vn < 1e-300) return {0, 0, 0};
  const double k = 2 * std::atan2(vn, w) / vn;
  return {k * x, k * y, k * z};
}

std::array<double, 9> mul3(const double* A, const double* B) {
  std::array<double, 9> C{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) C[i * 3 + j] += A[i * 3 + k] * B[k * 3 + j];
  return C;
}

std::array<double, 9> mul3_tn(const double* A, const double* B) {
  std::array<double, 9> C{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) C[i * 3 + j] += A[k * 3 + i] * B[k * 3 + j];
  return C;
}

std::array<double, 3> orientation_error(const double* R_desired, const double* R_current) {
  std::array<double, 9> Rc_t{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Rc_t[i * 3 + j] = R_current[j * 3 + i];
  const auto delta = mul3(R_desired, Rc_t.data());
  return axis_angle_from_rotation(delta.data());
}

}  // namespace dia::models::dense
