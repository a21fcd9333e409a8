/*
 * The rest state of a servo system: Newton on its static equilibrium equations.
 */
#include <math.h>
#include <stdlib.h>

#include "kernels.h"

int servo_rest(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int servo_rest_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);

/*
 * Static equilibrium (the rest state): Newton on r(x; gamma, pi) = 0 with its exact Jacobian, from
 * casadi-generated `servo_rest` (inputs x, gamma, pi; outputs r, J). x is updated in place. Stops
 * when max |r| <= tol or max |dx| <= step_tol; returns the number of iterations, or -1 when the
 * Jacobian is singular or the iterate is not finite. *residual is max |r| at the returned x.
 * Only an exactly zero pivot counts as singular: at rest the swing angles of a crane enter the
 * static equations only through the output position, so the Jacobian is nearly singular there by
 * nature (condition ~1e16), while the residual of those rows is zero.
 */
int servo_rest_solve(int n_x, double* x, const double* gamma, const double* model, double tol,
                     double step_tol, int max_iter, double* residual) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  servo_rest_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const double** arg = malloc(sizeof(double*) * (size_t)(sz_arg > 3 ? sz_arg : 3));
  double** res = malloc(sizeof(double*) * (size_t)(sz_res > 2 ? sz_res : 2));
  casadi_int* iw = malloc(sizeof(casadi_int) * (size_t)(sz_iw + 1));
  double* w = malloc(sizeof(double) * (size_t)(sz_w + 1));
  double* r = malloc(sizeof(double) * (size_t)n_x);
  double* jac = malloc(sizeof(double) * (size_t)(n_x * n_x));
  arg[0] = x; arg[1] = gamma; arg[2] = model; res[0] = r; res[1] = jac;
  int it = 0, outcome = -1;
  for (;;) {
    servo_rest(arg, res, iw, w, 0);
    double rn = 0.0;
    int finite = 1;
    for (int i = 0; i < n_x; ++i) {
      if (!isfinite(r[i])) finite = 0;
      if (fabs(r[i]) > rn) rn = fabs(r[i]);
    }
    *residual = rn;
    if (!finite) break;
    if (rn <= tol || it >= max_iter) { outcome = it; break; }
    if (crane_lu_solve(n_x, jac, r, 0.0)) break;
    double step = 0.0;
    for (int i = 0; i < n_x; ++i) {
      x[i] -= r[i];
      if (!(fabs(r[i]) <= step)) step = fabs(r[i]);
    }
    ++it;
    if (!isfinite(step)) break;
    if (step <= step_tol) {
      servo_rest(arg, res, iw, w, 0);
      rn = 0.0;
      for (int i = 0; i < n_x; ++i) if (!(fabs(r[i]) <= rn)) rn = fabs(r[i]);
      *residual = rn;
      outcome = it;
      break;
    }
  }
  free(arg); free(res); free(iw); free(w); free(r); free(jac);
  return outcome;
}
