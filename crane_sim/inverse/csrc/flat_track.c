/*
 * The crane's pose from its flat output, sample after sample: the compiled closed form.
 *
 * For a load on a hoisted rope the pose q is fixed by the load position and the rope direction,
 * K(q) = [Phi(q); e(q)] = [gamma; e_d] (e = dPhi/dq_hoist, the hoist's axis in world axes; the
 * same map as crane_sim.model.kinematics.RopeKinematics). Of the three rows of e the one along
 * e_d's largest component follows from |e| = 1, which leaves a square system of N_POSE = 5 rows
 * (3 for the load, 2 for a direction): the crane has 5 coordinates, rotary or gantry alike.
 * Per sample k:
 *
 *   K(q) = target_k               by Newton from the Taylor prediction q + q' h + q'' h^2 / 2
 *                                 off sample k - 1 (h = t_k - t_{k-1}): a continuation,
 *                                 connected to the first pose (q[0] on entry),
 *   J(q) q' = rate_k               (J = dK/dq, the 5 kept rows),
 *   J(q) q'' = accel_k - Jdot q'   (Jdot q' from casadi's `flat_bias`).
 *
 * Newton stops as RopeKinematics.solve does (an update below tol relative to 1 + |q_i|, one above
 * lost_step, or max_iter updates) and has converged where |K(q) - target| <= residual_tol (1 + |gamma|);
 * J's factors of the last Newton update serve q' and q'' too (see newton()).
 * `flat_solve` runs the same Newton on independent targets, each from its own guess (the starts of
 * RopeKinematics.find). `flat_pose(q, pi) -> (K (6), J (6 x 5))` and `flat_bias(q, v, pi) -> Jdot v
 * (6)` are generated from the casadi twin.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kernels.h"

#define N_POSE 5
#define N_ROWS 6

static void kept_rows(const double* target, int* rows) {
  int drop = 3;
  for (int k = 4; k < N_ROWS; ++k)
    if (fabs(target[k]) > fabs(target[drop])) drop = k;
  for (int k = 0, j = 0; k < N_ROWS; ++k)
    if (k != drop) rows[j++] = k;
}

/* The LU factors of J's kept rows (J 6 x 5 column-major). 0 if regular. */
typedef struct {
  double lu[N_POSE * N_POSE];
  int perm[N_POSE], rows[N_POSE];
} kept_factors;

static int factor_kept(const double* jac, kept_factors* f) {
  for (int c = 0; c < N_POSE; ++c)
    for (int r = 0; r < N_POSE; ++r) f->lu[r + c * N_POSE] = jac[f->rows[r] + c * N_ROWS];
  return crane_lu_factor(N_POSE, f->lu, f->perm, 0.0);
}

/* x = J_kept^-1 rhs_kept from the factors. */
static void apply_kept(const kept_factors* f, const double* rhs, double* x) {
  for (int r = 0; r < N_POSE; ++r) x[r] = rhs[f->rows[r]];
  crane_lu_apply(N_POSE, f->lu, f->perm, x);
}

/* Newton's settings are RopeKinematics's (crane_sim.model.kinematics), passed in. */
typedef struct {
  double tol, residual_tol, lost_step;
  int max_iter;
} newton_settings;

typedef struct {
  kernel_workspace pose, bias;
  newton_settings set;
  double value[N_ROWS], jac[N_ROWS * N_POSE];
} flat_newton;

static int flat_newton_new(flat_newton* nt, casadi_fn pose, casadi_work_fn pose_work, casadi_fn bias,
                           casadi_work_fn bias_work, const double* params,
                           const newton_settings* set) {
  memset(nt, 0, sizeof(*nt)); /* the buffers NULL: free is safe after any failure */
  if (kernel_workspace_new(&nt->pose, pose, pose_work, 2, 2)) return 1;
  if (bias && kernel_workspace_new(&nt->bias, bias, bias_work, 3, 1)) return 1;
  nt->set = *set;
  nt->pose.arg[1] = params; nt->pose.res[0] = nt->value; nt->pose.res[1] = nt->jac;
  return 0;
}

/* Newton on K(q) = target from q (in place), the kept rows in f->rows. 1 if converged, 0 if not,
 * -1 where J was singular (RopeKinematics.solve takes a least-squares step there). On return K,
 * J and f (J's factors) are of the last pose evaluated: where Newton stopped on an update below
 * tol, the pose that update was taken at (the update moves q by less than 1e-14 relative, so J
 * and the residual are those of the result to rounding; evaluating K and J once more would not
 * change the solution, only cost a third of a sample's time), else the final q. */
static int newton(flat_newton* nt, const double* target, double* q, kept_factors* f) {
  double rhs[N_ROWS], step[N_POSE];
  int small = 0;
  nt->pose.arg[0] = q;
  for (int it = 0; it < nt->set.max_iter && !small; ++it) {
    kernel_call(&nt->pose);
    for (int k = 0; k < N_ROWS; ++k) rhs[k] = target[k] - nt->value[k];
    if (factor_kept(nt->jac, f)) return -1;
    apply_kept(f, rhs, step);
    int lost = 0;
    small = 1;
    for (int k = 0; k < N_POSE; ++k) {
      q[k] += step[k];
      if (!(fabs(step[k]) <= nt->set.tol * (1.0 + fabs(q[k])))) small = 0;
      if (!(fabs(step[k]) <= nt->set.lost_step)) lost = 1;
    }
    if (lost) break;
  }
  if (!small) {
    kernel_call(&nt->pose);
    if (factor_kept(nt->jac, f)) return -1;
  }
  double error = 0.0;
  for (int k = 0; k < N_ROWS; ++k) error += (nt->value[k] - target[k]) * (nt->value[k] - target[k]);
  double scale = 1.0 + sqrt(target[0] * target[0] + target[1] * target[1] + target[2] * target[2]);
  return sqrt(error) <= nt->set.residual_tol * scale; /* false for NaN too */
}

/* Newton on each of `count` targets (6 each) from its guess in q (5 each, overwritten); converged
 * gets 1 or 0 per target. Returns -1, or the first target where J was singular (or no memory: 0). */
long flat_solve(casadi_fn pose, casadi_work_fn pose_work, long count, const double* target,
                const double* params, const newton_settings* set, double* q, int* converged) {
  flat_newton nt;
  long failed = -1;
  if (flat_newton_new(&nt, pose, pose_work, NULL, NULL, params, set))
    failed = 0;
  kept_factors f;
  for (long i = 0; i < count && failed < 0; ++i) {
    kept_rows(target + i * N_ROWS, f.rows);
    int ok = newton(&nt, target + i * N_ROWS, q + i * N_POSE, &f);
    if (ok < 0) failed = i;
    converged[i] = ok > 0;
  }
  kernel_workspace_free(&nt.pose);
  kernel_workspace_free(&nt.bias);
  return failed;
}

/* The poses along the samples from q[0] (see above). Returns -1 when every sample converged,
 * else the failing sample's index. */
long flat_track(casadi_fn pose, casadi_work_fn pose_work, casadi_fn bias, casadi_work_fn bias_work,
                long count, const double* t, const double* target, const double* rate,
                const double* accel, const double* params, const newton_settings* set, double* q,
                double* dq, double* ddq) {
  flat_newton nt;
  long failed = -1;
  if (flat_newton_new(&nt, pose, pose_work, bias, bias_work, params, set))
    failed = 0;
  double bias_value[N_ROWS], rhs[N_ROWS];
  kept_factors f;
  if (failed < 0) { nt.bias.arg[2] = params; nt.bias.res[0] = bias_value; }
  for (long i = 0; i < count && failed < 0; ++i) {
    double* qi = q + i * N_POSE;
    const double* ti = target + i * N_ROWS;
    if (i > 0) {
      double h = t[i] - t[i - 1];
      const double *q0 = qi - N_POSE, *v0 = dq + (i - 1) * N_POSE, *a0 = ddq + (i - 1) * N_POSE;
      for (int k = 0; k < N_POSE; ++k) qi[k] = q0[k] + h * (v0[k] + 0.5 * h * a0[k]);
    }
    kept_rows(ti, f.rows);
    if (newton(&nt, ti, qi, &f) <= 0) { failed = i; break; }
    apply_kept(&f, rate + i * N_ROWS, dq + i * N_POSE);
    nt.bias.arg[0] = qi; nt.bias.arg[1] = dq + i * N_POSE;
    kernel_call(&nt.bias);
    for (int k = 0; k < N_ROWS; ++k) rhs[k] = accel[i * N_ROWS + k] - bias_value[k];
    apply_kept(&f, rhs, ddq + i * N_POSE);
  }
  kernel_workspace_free(&nt.pose);
  kernel_workspace_free(&nt.bias);
  return failed;
}
