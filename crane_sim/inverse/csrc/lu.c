/*
 * Dense LU with partial pivoting, shared by the Newton solvers (bdf_newton.c, rest_newton.c,
 * flat_track.c).
 */
#include <math.h>

#include "kernels.h"

/* Factor A (column-major n x n) in place: U on and above the diagonal, the multipliers below it,
 * perm[k] the row swapped with row k at step k. 0 if regular: a pivot at or below pivot_tol times
 * the largest entry of its own column of A counts as singular. The test is per column because the
 * columns of the iteration matrix differ by many orders of magnitude (q, v and u columns scale
 * with 1/dt, 1 and r_w), so one global threshold would misfire. */
int crane_lu_factor(int n, double* a, int* perm, double pivot_tol) {
  double column_size[MAX_NZ];
  if (n > MAX_NZ) return 1;
  for (int j = 0; j < n; ++j) {
    column_size[j] = 0.0;
    for (int i = 0; i < n; ++i) {
      double v = fabs(a[i + j * n]);
      if (v > column_size[j]) column_size[j] = v;
    }
  }
  for (int k = 0; k < n; ++k) {
    double tiny = pivot_tol * column_size[k];
    int p = k;
    double best = fabs(a[k + k * n]);
    for (int i = k + 1; i < n; ++i) {
      double v = fabs(a[i + k * n]);
      if (v > best) { best = v; p = i; }
    }
    if (!(best > tiny)) return 1;
    perm[k] = p;
    if (p != k) /* the columns still to eliminate; the multipliers stay with their step */
      for (int j = k; j < n; ++j) {
        double t = a[k + j * n]; a[k + j * n] = a[p + j * n]; a[p + j * n] = t;
      }
    double inv = 1.0 / a[k + k * n];
    for (int i = k + 1; i < n; ++i) {
      double f = a[i + k * n] * inv;
      a[i + k * n] = f;
      if (f == 0.0) continue;
      for (int j = k + 1; j < n; ++j) a[i + j * n] -= f * a[k + j * n];
    }
  }
  return 0;
}

/* b = A^-1 b in place from the factors of crane_lu_factor: the swaps and eliminations in the order
 * they were made, then back substitution. */
void crane_lu_apply(int n, const double* lu, const int* perm, double* b) {
  for (int k = 0; k < n; ++k) {
    if (perm[k] != k) { double t = b[k]; b[k] = b[perm[k]]; b[perm[k]] = t; }
    for (int i = k + 1; i < n; ++i) {
      double f = lu[i + k * n];
      if (f != 0.0) b[i] -= f * b[k];
    }
  }
  for (int i = n - 1; i >= 0; --i) {
    double s = b[i];
    for (int j = i + 1; j < n; ++j) s -= lu[i + j * n] * b[j];
    b[i] = s / lu[i + i * n];
  }
}

/* Solve A x = b in place (A overwritten by its factors); 0 if regular (see crane_lu_factor). */
int crane_lu_solve(int n, double* a, double* b, double pivot_tol) {
  int perm[MAX_NZ];
  if (crane_lu_factor(n, a, perm, pivot_tol)) return 1;
  crane_lu_apply(n, a, perm, b);
  return 0;
}
