/*
 * Fixed-step BDF-k stepper with Newton's method for the servo-constraint equations (5.1).
 *
 * The residual r(z; p) and its exact dense Jacobian J = dr/dz come from casadi-generated code
 * (function `servo_residual`, inputs z and p, outputs r and J, column-major). z = [q, v, u].
 * The parameters p of one step are [a0, qh (nq), vh (nq), ref (n_ref), model (n_par)], where the BDF
 * derivative of y at t_{n+1} is a0 * y_{n+1} + yh with a0 = alpha_0 / dt and
 * yh = sum_{j>=1} alpha_j y_{n+1-j} / dt, and model holds the model's parameters pi (masses, damping,
 * ...: crane_sim.model.structure), the same for every step.
 * The history (order rows of q and of v, most recent first) is updated in place, so the same
 * routine advances a whole run (n_steps > 1) or one controller step (n_steps = 1).
 *
 * Newton stops when max_i weight_i |dz_i| / (1 + |z_i|) <= tol. The weights (1 for q, dt for v,
 * dt^2 for u) are the usual scaling of index-2 and index-3 variables (Hairer & Wanner, VII.3):
 * the iteration matrix of an index-3 DAE has a condition number ~ dt^-3, so unweighted updates of u
 * stall at round-off.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kernels.h"

/* A pivot below this fraction of its column's largest entry makes the iteration matrix singular. */
#define SINGULAR_PIVOT 1e-13

int servo_residual(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int servo_residual_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);

/*
 * Returns -1 when every step converged, otherwise the index (0-based) of the step that failed;
 * that step's row of z then holds the last Newton iterate. status[step] is 0 (converged),
 * 1 (iteration cap), 2 (singular Jacobian) or 3 (non-finite residual).
 */
int servo_bdf_run(int nq, int nz, int n_ref, int n_par, int n_steps, int order, double dt,
                  const double* alpha, const double* ref, const double* model, const double* weight,
                  double tol, int max_iter,
                  const double* z_before, double* z, double* q_hist, double* v_hist,
                  int* iterations, double* residual_norm, int* status) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  servo_residual_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  int np = 1 + 2 * nq + n_ref + n_par;
  const double** arg = malloc(sizeof(double*) * (size_t)(sz_arg > 2 ? sz_arg : 2));
  double** res = malloc(sizeof(double*) * (size_t)(sz_res > 2 ? sz_res : 2));
  casadi_int* iw = malloc(sizeof(casadi_int) * (size_t)(sz_iw + 1));
  double* w = malloc(sizeof(double) * (size_t)(sz_w + 1));
  double* p = malloc(sizeof(double) * (size_t)np);
  double* r = malloc(sizeof(double) * (size_t)nz);
  double* jac = malloc(sizeof(double) * (size_t)(nz * nz));
  int failed = -1;
  double a0 = alpha[0] / dt;
  if (n_par > 0) memcpy(p + 1 + 2 * nq + n_ref, model, sizeof(double) * (size_t)n_par);
  for (int step = 0; step < n_steps && failed < 0; ++step) {
    const double* zn = z + (size_t)step * nz;
    double* znew = z + (size_t)(step + 1) * nz;
    const double* zprev = step > 0 ? z + (size_t)(step - 1) * nz : z_before;
    for (int i = 0; i < nz; ++i) znew[i] = zprev ? 2.0 * zn[i] - zprev[i] : zn[i];
    p[0] = a0;
    for (int i = 0; i < nq; ++i) {
      double sq = 0.0, sv = 0.0;
      for (int j = 1; j <= order; ++j) {
        sq += alpha[j] * q_hist[(j - 1) * nq + i];
        sv += alpha[j] * v_hist[(j - 1) * nq + i];
      }
      p[1 + i] = sq / dt;
      p[1 + nq + i] = sv / dt;
    }
    memcpy(p + 1 + 2 * nq, ref + (size_t)step * n_ref, sizeof(double) * (size_t)n_ref);
    arg[0] = znew; arg[1] = p; res[0] = r; res[1] = jac;
    int it = 0, st = 1;
    double rn = 0.0;
    while (it < max_iter) {
      servo_residual(arg, res, iw, w, 0);
      rn = 0.0;
      int finite = 1;
      for (int i = 0; i < nz; ++i) {
        if (!isfinite(r[i])) finite = 0;
        if (fabs(r[i]) > rn) rn = fabs(r[i]);
      }
      for (int i = 0; i < nz * nz && finite; ++i) if (!isfinite(jac[i])) finite = 0;
      if (!finite) { st = 3; break; }
      for (int i = 0; i < nz; ++i) r[i] = -r[i];
      if (crane_lu_solve(nz, jac, r, SINGULAR_PIVOT)) { st = 2; break; }
      double dz = 0.0;
      for (int i = 0; i < nz; ++i) {
        znew[i] += r[i];
        double sc = weight[i] * fabs(r[i]) / (1.0 + fabs(znew[i]));
        if (!(sc <= dz)) dz = sc; /* a NaN update makes dz NaN: never "converged" */
      }
      if (!isfinite(dz)) { st = 3; break; }
      ++it;
      if (dz <= tol) { st = 0; break; }
    }
    iterations[step] = it;
    residual_norm[step] = rn;
    status[step] = st;
    if (st != 0) { failed = step; break; }
    for (int j = order - 1; j > 0; --j) {
      memcpy(q_hist + j * nq, q_hist + (j - 1) * nq, sizeof(double) * (size_t)nq);
      memcpy(v_hist + j * nq, v_hist + (j - 1) * nq, sizeof(double) * (size_t)nq);
    }
    memcpy(q_hist, znew, sizeof(double) * (size_t)nq);
    memcpy(v_hist, znew + nq, sizeof(double) * (size_t)nq);
  }
  free(arg); free(res); free(iw); free(w); free(p); free(r); free(jac);
  return failed;
}

