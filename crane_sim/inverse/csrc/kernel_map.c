/*
 * Evaluate a casadi-generated function at many samples, and singular values of many small matrices.
 *
 * kernel_map is casadi's Function.map in compiled code: input k of sample i is in[k] + i * in_stride[k]
 * (stride 0: the same input for every sample), output k of sample i goes to
 * out[k] + i * out_stride[k]. So diagnostics along a run of N samples cost N calls of the generated
 * code and nothing else.
 */
#include <math.h>
#include <stdlib.h>

#include "kernels.h"

int kernel_workspace_new(kernel_workspace* ws, casadi_fn fn, casadi_work_fn work, int n_in,
                         int n_out) {
  casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
  if (work) work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_arg < n_in) sz_arg = n_in;
  if (sz_res < n_out) sz_res = n_out;
  ws->fn = fn;
  ws->arg = malloc(sizeof(double*) * (size_t)sz_arg);
  ws->res = malloc(sizeof(double*) * (size_t)sz_res);
  ws->iw = malloc(sizeof(casadi_int) * (size_t)(sz_iw + 1));
  ws->w = malloc(sizeof(double) * (size_t)(sz_w + 1));
  return ws->arg && ws->res && ws->iw && ws->w ? 0 : 1;
}

void kernel_workspace_free(kernel_workspace* ws) {
  free(ws->arg); free(ws->res); free(ws->iw); free(ws->w);
  ws->arg = NULL; ws->res = NULL; ws->iw = NULL; ws->w = NULL;
}

int kernel_map(casadi_fn fn, casadi_work_fn work, long n_samples, int n_in, const double** in,
               const long* in_stride, int n_out, double** out, const long* out_stride) {
  kernel_workspace ws;
  if (kernel_workspace_new(&ws, fn, work, n_in, n_out)) { kernel_workspace_free(&ws); return 1; }
  int failed = 0;
  for (long i = 0; i < n_samples && !failed; ++i) {
    for (int k = 0; k < n_in; ++k) ws.arg[k] = in[k] + i * in_stride[k];
    for (int k = 0; k < n_out; ++k) ws.res[k] = out[k] + i * out_stride[k];
    failed = kernel_call(&ws);
  }
  kernel_workspace_free(&ws);
  return failed;
}

/*
 * Singular values (descending) of n_samples matrices of m x n, column-major, one after the other;
 * sv receives min(m, n) values per matrix. One-sided Jacobi (Hestenes): orthogonalise the columns
 * of A (of A^T when n > m) by plane rotations; the column norms are then the singular values, to
 * high relative accuracy, so even a condition number of 1e12 is measured correctly. A pair is left
 * as it is once orthogonal to 1e-15, or when one of its columns is below 1e-15 of A's Frobenius norm
 * (rounding noise of A's entries: rotating it against the others only stirs the noise, for up to
 * all 60 sweeps, as for the rank-1 C M^-1 B^T of the rotary crane's maneuver 1).
 */
#define SV_MAX 16
int singular_values(long n_samples, int m, int n, const double* a, double* sv) {
  int rows = m >= n ? m : n, cols = m >= n ? n : m;
  if (rows > SV_MAX) return 1;
  double u[SV_MAX * SV_MAX];
  for (long s = 0; s < n_samples; ++s) {
    const double* as = a + s * (long)m * n;
    for (int j = 0; j < cols; ++j)
      for (int i = 0; i < rows; ++i)
        u[i + j * rows] = m >= n ? as[i + j * m] : as[j + i * m];
    double noise = 0.0; /* (1e-15 |A|_F)^2 */
    for (int i = 0; i < rows * cols; ++i) noise += u[i] * u[i];
    noise *= 1e-30;
    for (int sweep = 0; sweep < 60; ++sweep) {
      int rotated = 0;
      for (int p = 0; p < cols - 1; ++p) {
        for (int q = p + 1; q < cols; ++q) {
          double alpha = 0.0, beta = 0.0, gamma = 0.0;
          for (int i = 0; i < rows; ++i) {
            double x = u[i + p * rows], y = u[i + q * rows];
            alpha += x * x; beta += y * y; gamma += x * y;
          }
          if (gamma == 0.0 || fabs(gamma) <= 1e-15 * sqrt(alpha * beta) || alpha <= noise ||
              beta <= noise)
            continue;
          rotated = 1;
          double zeta = (beta - alpha) / (2.0 * gamma);
          double t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
          double c = 1.0 / sqrt(1.0 + t * t), sn = c * t;
          for (int i = 0; i < rows; ++i) {
            double x = u[i + p * rows], y = u[i + q * rows];
            u[i + p * rows] = c * x - sn * y;
            u[i + q * rows] = sn * x + c * y;
          }
        }
      }
      if (!rotated) break;
    }
    double* out = sv + s * cols;
    for (int j = 0; j < cols; ++j) {
      double norm = 0.0;
      for (int i = 0; i < rows; ++i) norm += u[i + j * rows] * u[i + j * rows];
      out[j] = sqrt(norm);
    }
    for (int j = 1; j < cols; ++j)  /* insertion sort, descending */
      for (int k = j; k > 0 && out[k] > out[k - 1]; --k) {
        double t = out[k]; out[k] = out[k - 1]; out[k - 1] = t;
      }
  }
  return 0;
}
