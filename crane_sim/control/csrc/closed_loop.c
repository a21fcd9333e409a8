/*
 * The closed loop of section 5.2 in compiled code: hybrid controller + plant, sample by sample.
 *
 * Generic over the model: the controller is the servo stepper of the control model
 * (servo_bdf_run of its kernels library, one BDF step (5.1) per control period with the
 * stabilising term s = alpha c' + beta c + gamma int c of (5.2)), and the plant is the casadi-generated
 * forward dynamics and output motion of the real crane's kernels (its own parameters pi: masses,
 * damping), both called through pointers. The plant is integrated by classical RK4 with `substeps`
 * sub-steps per control period under zero-order hold; the force on its output point (the wind) is
 * read from a table at the RK4 stage times. This is crane_sim.control.hybrid.simulate step for step;
 * that Python loop composes the messages of a stop from what this one records.
 *
 * Per sample i: measure the output (position, velocity) and its error c = Phi - gamma_d(t_i);
 * check the sample (finite state, joint limits, and |c| <= divergence_limit in closed loop); the
 * controller's u_{i+1} (or the feedforward in open loop) is held on [t_i, t_{i+1}]; check it (finite,
 * |u_k| <= input_limit_k); record the plant's acceleration at t_i; advance the plant to t_{i+1}.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "kernels.h"

typedef int (*servo_bdf_run_fn)(int nq, int nz, int n_ref, int n_par, int n_steps, int order,
                                double dt, const double* alpha, const double* ref,
                                const double* model, const double* weight, double tol,
                                int max_iter, const double* z_before, double* z, double* q_hist,
                                double* v_hist, int* iterations, double* residual_norm, int* status);

/* What stopped the loop (returned in *stop_code); the sample index is the return value. */
enum { LOOP_OK = 0, LOOP_BAD_SAMPLE = 1, LOOP_CONTROLLER = 2, LOOP_BAD_INPUT = 3, LOOP_NO_MEMORY = 4 };

typedef struct {
  /* sizes */
  int nq, n_u, count, substeps, closed;
  double dt, control_dt; /* the plant's period t_1 - t_0 and the controller's step */
  /* the plant: forward_dynamics(q, v, u, f, pi) -> a and output_motion(q, v, a, pi) -> (p, pv, pa) */
  casadi_fn dynamics, output;
  casadi_work_fn dynamics_work, output_work;
  const double* plant_params;
  const double* stage_force;  /* (count - 1) x substeps x 3 stage times x 3, or NULL: no force */
  const double* sample_force; /* count x 3, or NULL */
  /* the controller: servo_bdf_run of the control model, its settings and gains (alpha, beta, gamma) */
  servo_bdf_run_fn step;
  int order, n_par, max_iter;
  const double* bdf_alpha;
  const double* control_params;
  const double* weight;
  double tol;
  const double* gains;
  /* reference gamma_d, its rate and acceleration (count x 3 each), feedforward (count x n_u) */
  const double *gamma, *dgamma, *ddgamma, *feedforward;
  /* limits: joint limits (nq each), divergence limit of |c|, input limits (n_u) */
  const double *lower, *upper, *input_limit;
  double divergence_limit;
} loop_spec;

static double seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int sample_ok(const loop_spec* s, const double* q, const double* error) {
  for (int k = 0; k < s->nq; ++k) if (!isfinite(q[k])) return 0;
  for (int k = 0; k < s->nq; ++k) if (q[k] < s->lower[k] || q[k] > s->upper[k]) return 0;
  if (s->closed) {
    double size = sqrt(error[0] * error[0] + error[1] * error[1] + error[2] * error[2]);
    if (size > s->divergence_limit) return 0;
  }
  return 1;
}

static int input_ok(const loop_spec* s, const double* u) {
  for (int k = 0; k < s->n_u; ++k) if (!isfinite(u[k])) return 0;
  for (int k = 0; k < s->n_u; ++k) if (fabs(u[k]) > s->input_limit[k]) return 0;
  return 1;
}

static void accelerate(kernel_workspace* ws, const double* q, const double* v, const double* u,
                       const double* force, double* a) {
  ws->arg[0] = q; ws->arg[1] = v; ws->arg[2] = u; ws->arg[3] = force; ws->res[0] = a;
  kernel_call(ws);
}

/*
 * Outputs (row per sample, C order): q, v, acc (count x nq), u, u_ff (count x n_u), load,
 * load_velocity, error (count x 3), step_times (count - 1). Controller state (in/out): z (2 x nz:
 * current and next), z_before (nz), q_hist, v_hist (order x nq), ref (9), iterations, residual,
 * status (1 each): on a controller failure they hold what the failing step saw. u_stop (n_u): the
 * rejected input of a LOOP_BAD_INPUT stop. Returns the index of the stopped sample, or count.
 */
int closed_loop_run(const loop_spec* s, const double* q0, double* q_out, double* v_out,
                    double* acc_out, double* u_out, double* u_ff_out, double* load_out,
                    double* load_velocity_out, double* error_out, double* step_times, double* z,
                    double* z_before, double* q_hist, double* v_hist, double* ref, int* iterations,
                    double* residual, int* status, double* u_stop, int* stop_code) {
  const int nq = s->nq, n_u = s->n_u, nz = 2 * nq + n_u;
  kernel_workspace dyn, out;
  int ok_dyn = !kernel_workspace_new(&dyn, s->dynamics, s->dynamics_work, 5, 1);
  int ok_out = !kernel_workspace_new(&out, s->output, s->output_work, 4, 3);
  double* buf = malloc(sizeof(double) * (size_t)(13 * nq + 9 + n_u));
  if (!ok_dyn || !ok_out || !buf) {
    kernel_workspace_free(&dyn); kernel_workspace_free(&out); free(buf);
    *stop_code = LOOP_NO_MEMORY;
    return 0;
  }
  double *q = buf, *v = q + nq, *a1 = v + nq, *a2 = a1 + nq, *a3 = a2 + nq, *a4 = a3 + nq;
  double *q2 = a4 + nq, *v2 = q2 + nq, *q3 = v2 + nq, *v3 = q3 + nq, *q4 = v3 + nq, *v4 = q4 + nq;
  double *zero_accel = v4 + nq, *unused_acc = zero_accel + nq, *zero_force = unused_acc + 3;
  double* integral = zero_force + 3;
  double* u = integral + 3;
  memset(zero_accel, 0, sizeof(double) * (size_t)nq);
  memset(zero_force, 0, sizeof(double) * 3);
  memset(integral, 0, sizeof(double) * 3);
  memcpy(q, q0, sizeof(double) * (size_t)nq);
  memset(v, 0, sizeof(double) * (size_t)nq);
  const double h = s->dt / s->substeps;
  int started = 0, stopped = s->count;
  *stop_code = LOOP_OK;
  out.arg[3] = s->plant_params;
  dyn.arg[4] = s->plant_params;
  for (int i = 0; i < s->count; ++i) {
    double* load = load_out + (size_t)i * 3;
    double* load_velocity = load_velocity_out + (size_t)i * 3;
    double* error = error_out + (size_t)i * 3;
    out.arg[0] = q; out.arg[1] = v; out.arg[2] = zero_accel;
    out.res[0] = load; out.res[1] = load_velocity; out.res[2] = unused_acc;
    kernel_call(&out);
    for (int k = 0; k < 3; ++k) error[k] = load[k] - s->gamma[(size_t)i * 3 + k];
    memcpy(q_out + (size_t)i * nq, q, sizeof(double) * (size_t)nq);
    memcpy(v_out + (size_t)i * nq, v, sizeof(double) * (size_t)nq);
    const int last = i == s->count - 1;
    const double* u_ff = s->feedforward + (size_t)(last ? i : i + 1) * n_u;
    int code = sample_ok(s, q, error) ? LOOP_OK : LOOP_BAD_SAMPLE;
    memcpy(u, u_ff, sizeof(double) * (size_t)n_u);
    if (code == LOOP_OK && s->closed && !last) {
      double tick = seconds();
      const double* g = s->gains;
      for (int k = 0; k < 3; ++k) {
        integral[k] += error[k] * s->control_dt;
        double rate = load_velocity[k] - s->dgamma[(size_t)i * 3 + k];
        ref[k] = s->gamma[(size_t)(i + 1) * 3 + k];
        ref[3 + k] = s->ddgamma[(size_t)(i + 1) * 3 + k];
        ref[6 + k] = g[0] * rate + g[1] * error[k] + g[2] * integral[k];
      }
      int failed = s->step(nq, nz, 9, s->n_par, 1, s->order, s->control_dt, s->bdf_alpha, ref,
                           s->control_params, s->weight, s->tol, s->max_iter,
                           started ? z_before : NULL, z, q_hist, v_hist, iterations, residual,
                           status);
      step_times[i] = seconds() - tick;
      if (failed >= 0) {
        code = LOOP_CONTROLLER;
      } else {
        memcpy(z_before, z, sizeof(double) * (size_t)nz);
        memcpy(z, z + nz, sizeof(double) * (size_t)nz);
        started = 1;
        memcpy(u, z + nz + 2 * nq, sizeof(double) * (size_t)n_u);
      }
    } else if (code == LOOP_OK && s->closed) {
      memcpy(u, u_out + (size_t)(i - 1) * n_u, sizeof(double) * (size_t)n_u);
    }
    if (code == LOOP_OK && !input_ok(s, u)) {
      code = LOOP_BAD_INPUT;
      memcpy(u_stop, u, sizeof(double) * (size_t)n_u);
    }
    if (code != LOOP_OK) {
      memcpy(u_ff_out + (size_t)i * n_u, u_ff, sizeof(double) * (size_t)n_u);
      for (int k = 0; k < n_u; ++k) u_out[(size_t)i * n_u + k] = NAN;
      for (int k = 0; k < nq; ++k) acc_out[(size_t)i * nq + k] = NAN;
      *stop_code = code;
      stopped = i;
      break;
    }
    memcpy(u_out + (size_t)i * n_u, u, sizeof(double) * (size_t)n_u);
    memcpy(u_ff_out + (size_t)i * n_u, u_ff, sizeof(double) * (size_t)n_u);
    const double* f_now = s->sample_force ? s->sample_force + (size_t)i * 3 : zero_force;
    accelerate(&dyn, q, v, u, f_now, acc_out + (size_t)i * nq);
    if (last) break;
    for (int k = 0; k < s->substeps; ++k) {
      const double* f = s->stage_force
          ? s->stage_force + ((size_t)i * s->substeps + (size_t)k) * 9 : NULL;
      accelerate(&dyn, q, v, u, f ? f : zero_force, a1);
      for (int j = 0; j < nq; ++j) { q2[j] = q[j] + 0.5 * h * v[j]; v2[j] = v[j] + 0.5 * h * a1[j]; }
      accelerate(&dyn, q2, v2, u, f ? f + 3 : zero_force, a2);
      for (int j = 0; j < nq; ++j) { q3[j] = q[j] + 0.5 * h * v2[j]; v3[j] = v[j] + 0.5 * h * a2[j]; }
      accelerate(&dyn, q3, v3, u, f ? f + 3 : zero_force, a3);
      for (int j = 0; j < nq; ++j) { q4[j] = q[j] + h * v3[j]; v4[j] = v[j] + h * a3[j]; }
      accelerate(&dyn, q4, v4, u, f ? f + 6 : zero_force, a4);
      for (int j = 0; j < nq; ++j) {
        q[j] = q[j] + h / 6 * (v[j] + 2 * v2[j] + 2 * v3[j] + v4[j]);
        v[j] = v[j] + h / 6 * (a1[j] + 2 * a2[j] + 2 * a3[j] + a4[j]);
      }
    }
  }
  kernel_workspace_free(&dyn); kernel_workspace_free(&out); free(buf);
  return stopped;
}
