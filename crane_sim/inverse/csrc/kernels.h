/*
 * Shared declarations of crane_sim's C drivers and the casadi-generated functions they call.
 *
 * casadi generates, for a Function f, `int f(const double** arg, double** res, casadi_int* iw,
 * double* w, int mem)` and `int f_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
 * casadi_int* sz_w)` (work sizes). Every output is generated dense, so a matrix output is its
 * entries in column-major order.
 */
#ifndef CRANE_SIM_KERNELS_H
#define CRANE_SIM_KERNELS_H

typedef long long int casadi_int;
typedef int (*casadi_fn)(const double** arg, double** res, casadi_int* iw, double* w, int mem);
typedef int (*casadi_work_fn)(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                              casadi_int* sz_w);

/* Work buffers of one casadi function: allocate with kernel_workspace_new, free with _free. */
typedef struct {
  casadi_fn fn;
  const double** arg;
  double** res;
  casadi_int* iw;
  double* w;
} kernel_workspace;

int kernel_workspace_new(kernel_workspace* ws, casadi_fn fn, casadi_work_fn work, int n_in,
                         int n_out);
void kernel_workspace_free(kernel_workspace* ws);
static inline int kernel_call(kernel_workspace* ws) {
  return ws->fn(ws->arg, ws->res, ws->iw, ws->w, 0);
}

/* Dense LU with partial pivoting (lu.c), A column-major n x n and overwritten by its factors:
 * factor once and apply to many right-hand sides, or solve A x = b in place; 0 if regular. */
#define MAX_NZ 256
int crane_lu_factor(int n, double* a, int* perm, double pivot_tol);
void crane_lu_apply(int n, const double* lu, const int* perm, double* b);
int crane_lu_solve(int n, double* a, double* b, double pivot_tol);

#endif
