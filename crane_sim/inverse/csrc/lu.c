/*
 * Dense LU with partial pivoting, shared by the Newton solvers (bdf_newton.c, rest_newton.c).
 */
#include <math.h>

#include "kernels.h"

/* Solve A x = b in place (A column-major n x n, overwritten by its LU factors). 0 if regular:
 * a pivot at or below pivot_tol times the largest entry of its own column of A counts as singular.
 * The test is per column because the columns of the iteration matrix differ by many orders of
 * magnitude (q, v and u columns scale with 1/dt, 1 and r_w), so one global threshold would misfire. */
int crane_lu_solve(int n, double* a, double* b, double pivot_tol) {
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
    if (p != k) {
      for (int j = 0; j < n; ++j) {
        double t = a[k + j * n]; a[k + j * n] = a[p + j * n]; a[p + j * n] = t;
      }
      double t = b[k]; b[k] = b[p]; b[p] = t;
    }
    double inv = 1.0 / a[k + k * n];
    for (int i = k + 1; i < n; ++i) {
      double f = a[i + k * n] * inv;
      if (f == 0.0) continue;
      for (int j = k + 1; j < n; ++j) a[i + j * n] -= f * a[k + j * n];
      b[i] -= f * b[k];
    }
  }
  for (int i = n - 1; i >= 0; --i) {
    double s = b[i];
    for (int j = i + 1; j < n; ++j) s -= a[i + j * n] * b[j];
    b[i] = s / a[i + i * n];
  }
  return 0;
}

