// The few dense linear-algebra steps the arm controllers need (7 joints, 6-D task space),
// row-major, no allocation: a Cholesky factorisation and solve, the eigen-decomposition of
// a symmetric 3 x 3 matrix, and rotation helpers.
#pragma once

#include <array>

namespace dia::models::dense {

// In-place Cholesky factorisation A = L L^T of an SPD n x n matrix (the lower triangle
// receives L). Returns false (A partly overwritten) if A is not positive definite.
bool cholesky(double* A, int n);
// Solves L L^T x = b in place for `nrhs` right-hand sides stored as the columns of the
// n x nrhs matrix B (row-major).
void cholesky_solve(const double* L, int n, double* B, int nrhs);

// Eigen-decomposition of a symmetric 3 x 3 matrix (Jacobi rotations): A = V diag(w) V^T,
// the eigenvectors are V's columns.
void symmetric_eigen3(const double* A, double* w, double* V);
// The pseudo-inverse of a symmetric positive semi-definite 3 x 3 matrix that zeroes the
// inverse of every eigenvalue below `threshold` (robosuite's singularity handling).
void pinv_sym3(const double* A, double threshold, double* out);

// Rotation matrix (row-major) <-> axis-angle vector (axis * angle, angle in [0, pi]).
std::array<double, 9> rotation_from_axis_angle(const double* v);
std::array<double, 3> axis_angle_from_rotation(const double* R);
// The axis-angle vector of R_desired R_current^T: the rotation that takes the current
// orientation to the desired one, in the world frame.
std::array<double, 3> orientation_error(const double* R_desired, const double* R_current);
// C = A B for 3 x 3 matrices; A^T B.
std::array<double, 9> mul3(const double* A, const double* B);
std::array<double, 9> mul3_tn(const double* A, const double* B);

}  // namespace dia::models::dense
