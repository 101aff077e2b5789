/* test_bdf.c — unit tests of the BDF integrator (src/bdf.c) on problems with known solutions:
 * the linear test equation (accuracy, tolerance proportionality for each fixed order, order
 * selection), a harmonic oscillator, the stiff Robertson DAE, an index-1 DAE, the index-2
 * "mass driven by a velocity source", landing on tstop with interpolation, restart after a jump,
 * and a residual that fails. Work counters are printed, not asserted.
 *
 * The linear solver behind setup/solve is a small dense LU with partial pivoting kept here, so
 * the integrator is tested through its callbacks only, as the program uses it with KLU.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "bdf.h"
#include "test.h"

#define PI 3.14159265358979323846
#define MAXN 4

/* ---- dense LU with partial pivoting ----------------------------------------------------------- */

/* Factors the row-major n x n matrix a in place (PA = LU). Returns 1 when a pivot is zero. */
static int lu_factor(double *a, int *piv, int n) {
  for (int k = 0; k < n; k++) {
    int p = k;
    for (int i = k + 1; i < n; i++)
      if (fabs(a[i * n + k]) > fabs(a[p * n + k])) p = i;
    piv[k] = p;
    if (a[p * n + k] == 0) return 1;
    if (p != k)
      for (int j = 0; j < n; j++) {
        double s = a[k * n + j];
        a[k * n + j] = a[p * n + j];
        a[p * n + j] = s;
      }
    for (int i = k + 1; i < n; i++) {
      double l = a[i * n + k] /= a[k * n + k];
      for (int j = k + 1; j < n; j++) a[i * n + j] -= l * a[k * n + j];
    }
  }
  return 0;
}

static void lu_solve(const double *a, const int *piv, int n, double *b) {
  for (int k = 0; k < n; k++) {
    double s = b[k];
    b[k] = b[piv[k]];
    b[piv[k]] = s;
    for (int i = k + 1; i < n; i++) b[i] -= a[i * n + k] * b[k];
  }
  for (int k = n - 1; k >= 0; k--) {
    for (int j = k + 1; j < n; j++) b[k] -= a[k * n + j] * b[j];
    b[k] /= a[k * n + k];
  }
}

/* ---- test problems ---------------------------------------------------------------------------- */

typedef struct tprob tprob;
struct tprob {
  int n;
  int (*res)(const tprob *p, double t, const double *x, const double *xd, double *r);
  /* J = dF/dx + cj*dF/dxd, row-major */
  void (*jac)(const tprob *p, double t, const double *x, const double *xd, double cj, double *J);
  double lambda, w, m, tfail;
  double a[MAXN * MAXN];
  int piv[MAXN];
};

static int cb_res(void *u, double t, const double *x, const double *xd, double *r) {
  const tprob *p = u;
  return p->res(p, t, x, xd, r);
}

static int cb_setup(void *u, double t, const double *x, const double *xd, double cj) {
  tprob *p = u;
  p->jac(p, t, x, xd, cj, p->a);
  return lu_factor(p->a, p->piv, p->n);
}

static int cb_solve(void *u, double *b) {
  tprob *p = u;
  lu_solve(p->a, p->piv, p->n, b);
  return 0;
}

/* x' = lambda*x */
static int lin_res(const tprob *p, double t, const double *x, const double *xd, double *r) {
  r[0] = xd[0] - p->lambda * x[0];
  return 0;
}
static void lin_jac(const tprob *p, double t, const double *x, const double *xd, double cj, double *J) {
  J[0] = cj - p->lambda;
}

/* x' = v, v' = -w^2 x */
static int osc_res(const tprob *p, double t, const double *x, const double *xd, double *r) {
  r[0] = xd[0] - x[1];
  r[1] = xd[1] + p->w * p->w * x[0];
  return 0;
}
static void osc_jac(const tprob *p, double t, const double *x, const double *xd, double cj, double *J) {
  J[0] = cj, J[1] = -1;
  J[2] = p->w * p->w, J[3] = cj;
}

/* Robertson as a DAE: two kinetic equations and the conservation law. */
static int rob_res(const tprob *p, double t, const double *y, const double *yd, double *r) {
  r[0] = yd[0] + 0.04 * y[0] - 1e4 * y[1] * y[2];
  r[1] = yd[1] - 0.04 * y[0] + 1e4 * y[1] * y[2] + 3e7 * y[1] * y[1];
  r[2] = y[0] + y[1] + y[2] - 1;
  return 0;
}
static void rob_jac(const tprob *p, double t, const double *y, const double *yd, double cj, double *J) {
  J[0] = cj + 0.04, J[1] = -1e4 * y[2], J[2] = -1e4 * y[1];
  J[3] = -0.04, J[4] = cj + 1e4 * y[2] + 6e7 * y[1], J[5] = 1e4 * y[1];
  J[6] = 1, J[7] = 1, J[8] = 1;
}

/* Index 1: x' = -x + z, 0 = z - sin t */
static int dae1_res(const tprob *p, double t, const double *x, const double *xd, double *r) {
  r[0] = xd[0] + x[0] - x[1];
  r[1] = x[1] - sin(t);
  return 0;
}
static void dae1_jac(const tprob *p, double t, const double *x, const double *xd, double cj, double *J) {
  J[0] = cj + 1, J[1] = -1;
  J[2] = 0, J[3] = 1;
}

/* Mass m driven by a velocity source: unknowns v, F; m*v' + F = 0, v = sin t. */
static int vsrc_res(const tprob *p, double t, const double *x, const double *xd, double *r) {
  r[0] = p->m * xd[0] + x[1];
  r[1] = x[0] - sin(t);
  return 0;
}
static void vsrc_jac(const tprob *p, double t, const double *x, const double *xd, double cj, double *J) {
  J[0] = p->m * cj, J[1] = 1;
  J[2] = 1, J[3] = 0;
}

/* x' = -x, but F cannot be evaluated beyond tfail. */
static int fail_res(const tprob *p, double t, const double *x, const double *xd, double *r) {
  if (t > p->tfail) return 1;
  r[0] = xd[0] + x[0];
  return 0;
}

/* A matrix that no step size makes regular. */
static void zero_jac(const tprob *p, double t, const double *x, const double *xd, double cj, double *J) {
  J[0] = 0;
}

/* ---- helpers ------------------------------------------------------------------------------------ */

static bdf *make(tprob *p, const unsigned char *mask, double rtol, double atol, int maxord, double hmax) {
  bdf_problem bp = {
      .n = p->n, .user = p, .residual = cb_res, .setup = cb_setup, .solve = cb_solve, .err_mask = mask};
  bdf_opts o = {.rtol = rtol, .atol = atol, .hmax = hmax, .maxord = maxord};
  return bdf_new(&bp, &o);
}

static void report(const char *name, const bdf *b) {
  const bdf_stats *s = bdf_get_stats(b);
  printf("  %-34s steps %6ld  rejected %3ld (err %3ld, conv %3ld)  newton %6ld  setups %5ld  res %6ld\n",
         name, s->steps, s->rejected, s->err_fails, s->conv_fails, s->newton_iters, s->setups, s->residuals);
}

/* Integrates to tend; at each tout[i] (increasing) stores x (n values) from the interpolant.
 * Returns the status of the last step; *avg_order receives the mean order of the steps. */
static int run_outputs(bdf *b, int n, double tend, const double *tout, int nout, double *xout,
                       double *avg_order) {
  double t = bdf_t(b), xs[MAXN];
  int i = 0, rc = BDF_OK;
  long steps = 0;
  double osum = 0;
  while (i < nout && tout[i] <= t) { /* outputs at the start */
    bdf_interp(b, tout[i], xs, NULL);
    memcpy(xout + i * n, xs, (size_t)n * sizeof(double));
    i++;
  }
  while (t < tend) {
    rc = bdf_step(b, tend, &t);
    if (rc != BDF_OK) break;
    steps++;
    osum += bdf_get_stats(b)->order;
    while (i < nout && tout[i] <= t) {
      bdf_interp(b, tout[i], xs, NULL);
      memcpy(xout + i * n, xs, (size_t)n * sizeof(double));
      i++;
    }
  }
  if (avg_order) *avg_order = steps ? osum / steps : 0;
  return rc;
}

/* ---- 1. the linear test equation ------------------------------------------------------------- */

/* Largest error of x' = lambda x, x(0) = 1 on [0, 5] at the output points, relative to
 * rtol*|x| + atol (so 1 means "one local tolerance"). */
static double lin_error(tprob *p, double rtol, double atol, int maxord, double hmax, const char *name,
                        double *abs_err, double *avg_order, int *status) {
  static const double tout[] = {1e-4, 3e-4, 1e-3, 0.01, 0.1, 0.5, 1, 1.7, 2.5, 3.3, 4, 5};
  enum { NOUT = sizeof tout / sizeof tout[0] };
  double xout[NOUT], x0 = 1, xd0 = p->lambda;
  bdf *b = make(p, NULL, rtol, atol, maxord, hmax);
  bdf_init(b, 0, &x0, &xd0, 0);
  *status = run_outputs(b, 1, 5, tout, NOUT, xout, avg_order);
  double worst = 0, worst_abs = 0;
  for (int i = 0; i < NOUT; i++) {
    double ex = exp(p->lambda * tout[i]), e = fabs(xout[i] - ex);
    worst = fmax(worst, e / (rtol * fabs(ex) + atol));
    worst_abs = fmax(worst_abs, e);
  }
  if (abs_err) *abs_err = worst_abs;
  if (name) report(name, b);
  CHECK(bdf_t(b) == 5.0);
  bdf_free(b);
  return worst;
}

static void test_linear(void) {
  printf("1. x' = lambda x on [0, 5]\n");
  tprob p = {.n = 1, .res = lin_res, .jac = lin_jac};
  static const double lambdas[] = {-1, -10, 1, -1e4};
  char name[64];
  for (int i = 0; i < 4; i++) {
    p.lambda = lambdas[i];
    snprintf(name, sizeof name, "lambda %g, rtol 1e-6", p.lambda);
    int st;
    double avg;
    double abs_err;
    double rel = lin_error(&p, 1e-6, 1e-10, 0, 0, name, &abs_err, &avg, &st);
    printf("    error / (rtol*|x| + atol): %.3g   mean order %.2f\n", rel, avg);
    CHECK(st == BDF_OK);
    /* The global error is the sum of damped local errors, each kept below one tolerance: at
     * every output point it stays within 20 tolerances of that point (measured: 6 to 13), and
     * for the decaying solutions, within 10*rtol of the initial value 1. */
    CHECK(rel <= 20);
    if (p.lambda < 0) CHECK(abs_err <= 10 * 1e-6);
  }

  /* Every fixed maxord: the run completes, and the error falls with the tolerance as an order-k
   * method with per-step error control should: steps ~ tol^(-1/(k+1)) of local error tol give a
   * global error ~ tol^(k/(k+1)), so 1e4 in rtol is a factor 100, 464, 1000, 1585, 2154 for
   * k = 1..5. Assert at least half of it (and at least 100 for k >= 2): a method that fell back
   * to a lower order than maxord would fail this. */
  p.lambda = -1;
  long steps[6] = {0};
  for (int k = 1; k <= 5; k++) {
    int st1, st2;
    double e1, e2, avg;
    snprintf(name, sizeof name, "maxord %d, rtol 1e-4", k);
    lin_error(&p, 1e-4, 1e-7, k, 0, name, &e1, &avg, &st1);
    snprintf(name, sizeof name, "maxord %d, rtol 1e-8", k);
    lin_error(&p, 1e-8, 1e-11, k, 0, name, &e2, &avg, &st2);
    printf("    max error %.3g -> %.3g (ratio %.0f, theory %.0f), mean order at 1e-8 %.2f\n", e1, e2, e1 / e2,
           pow(1e4, k / (k + 1.0)), avg);
    CHECK(st1 == BDF_OK && st2 == BDF_OK);
    double expect = pow(1e4, k / (k + 1.0));
    CHECK(e1 >= 0.5 * expect * e2);
    if (k >= 2) CHECK(e1 >= 100 * e2);
    CHECK(avg <= k + 1e-12);
    /* a tighter tolerance costs steps */
    {
      double x0 = 1, xd0 = -1, t = 0;
      bdf *b = make(&p, NULL, 1e-8, 1e-11, k, 0);
      bdf_init(b, 0, &x0, &xd0, 0);
      while (t < 5 && bdf_step(b, 5, &t) == BDF_OK) {
      }
      steps[k] = bdf_get_stats(b)->steps;
      bdf_free(b);
    }
  }
  /* higher orders pay off at tight tolerances */
  for (int k = 2; k <= 5; k++) CHECK(steps[k] < steps[k - 1]);
  CHECK(steps[5] * 10 < steps[1]);

  /* Order selection: on a smooth problem at a tight tolerance, maxord 5 uses high orders. */
  int st;
  double avg;
  lin_error(&p, 1e-8, 1e-11, 5, 0, "maxord 5, rtol 1e-8 (order use)", NULL, &avg, &st);
  printf("    mean order %.2f\n", avg);
  CHECK(avg > 2.0);

  /* hmax is respected */
  {
    double x0 = 1, xd0 = -1, t = 0, hbig = 0;
    bdf *b = make(&p, NULL, 1e-4, 1e-7, 5, 0.05);
    bdf_init(b, 0, &x0, &xd0, 0);
    while (t < 5 && bdf_step(b, 5, &t) == BDF_OK) hbig = fmax(hbig, bdf_get_stats(b)->h);
    report("hmax 0.05", b);
    CHECK(t == 5.0);
    CHECK(hbig <= 0.05);
    CHECK(bdf_get_stats(b)->steps >= 100);
    bdf_free(b);
  }
}

/* ---- 2. harmonic oscillator -------------------------------------------------------------------- */

static void test_oscillator(void) {
  printf("2. harmonic oscillator, w = 2 pi, 10 periods, rtol 1e-7\n");
  tprob p = {.n = 2, .res = osc_res, .jac = osc_jac, .w = 2 * PI};
  double x0[2] = {1, 0}, xd0[2] = {0, -p.w * p.w}, t = 0;
  bdf *b = make(&p, NULL, 1e-7, 1e-10, 0, 0);
  bdf_init(b, 0, x0, xd0, 0);
  int rc = BDF_OK;
  double amp_err = 0, osum = 0;
  while (t < 10 && (rc = bdf_step(b, 10, &t)) == BDF_OK) {
    const double *x = bdf_x(b);
    amp_err = fmax(amp_err, fabs(hypot(x[0], x[1] / p.w) - 1));
    osum += bdf_get_stats(b)->order;
  }
  report("oscillator", b);
  const double *x = bdf_x(b);
  long steps = bdf_get_stats(b)->steps;
  printf("    amplitude error %.3g, x(10) - 1 = %.3g, mean order %.2f\n", amp_err, x[0] - 1, osum / steps);
  CHECK(rc == BDF_OK);
  CHECK(t == 10.0);
  CHECK(amp_err < 1e-4);          /* at every step */
  CHECK_NEAR(x[0], 1.0, 1e-4, 0); /* phase: cos(2 pi * 10) = 1 */
  CHECK_NEAR(x[1], 0.0, 1e-4 * p.w, 0);
  bdf_free(b);
}

/* ---- 3. Robertson ---------------------------------------------------------------------------- */

static void rob_run(double rtol, double atol, double tend, double *y, long *steps, int *status,
                    const char *name) {
  tprob p = {.n = 3, .res = rob_res, .jac = rob_jac};
  /* y3 is algebraic: it is 1 - y1 - y2 to rounding, far from what its own weight would demand */
  static const unsigned char mask[3] = {1, 1, 0};
  double y0[3] = {1, 0, 0}, yd0[3] = {-0.04, 0.04, 0}, t = 0;
  bdf *b = make(&p, mask, rtol, atol, 0, 0);
  bdf_init(b, 0, y0, yd0, 0);
  *status = BDF_OK;
  while (t < tend && (*status = bdf_step(b, tend, &t)) == BDF_OK) {
  }
  memcpy(y, bdf_x(b), 3 * sizeof(double));
  *steps = bdf_get_stats(b)->steps;
  report(name, b);
  CHECK(t == tend);
  bdf_free(b);
}

static void test_robertson(void) {
  printf("3. Robertson DAE\n");
  double y[3], yref[3];
  long steps;
  int st;
  rob_run(1e-7, 1e-13, 40, y, &steps, &st, "to t = 40, rtol 1e-7, atol 1e-13");
  printf("    y(40) = %.10g %.10g %.10g\n", y[0], y[1], y[2]);
  CHECK(st == BDF_OK);
  CHECK_NEAR(y[0], 0.7158270687, 0, 1e-4);
  CHECK_NEAR(y[1], 9.185534764e-6, 0, 1e-4);
  CHECK_NEAR(y[2], 0.2841637457, 0, 1e-4);
  CHECK(steps < 1000);

  /* Long run to 4e5: the conservation law holds, and the answer at a moderate tolerance agrees
   * with one at a tight tolerance (and with the published y1(4e5) = 4.94e-3 to 0.5%). */
  rob_run(1e-6, 1e-14, 4e5, y, &steps, &st, "to t = 4e5, rtol 1e-6, atol 1e-14");
  CHECK(st == BDF_OK);
  CHECK(steps < 1000);
  long steps_ref;
  rob_run(1e-10, 1e-16, 4e5, yref, &steps_ref, &st, "to t = 4e5, rtol 1e-10, atol 1e-16");
  printf("    y(4e5) = %.10g %.10g %.10g (rtol 1e-10: %.10g %.10g %.10g)\n", y[0], y[1], y[2], yref[0],
         yref[1], yref[2]);
  CHECK(st == BDF_OK);
  CHECK_NEAR(y[0] + y[1] + y[2], 1.0, 1e-12, 0);
  for (int i = 0; i < 3; i++) CHECK_NEAR(y[i], yref[i], 0, 1e-5);
  CHECK_NEAR(yref[0], 4.94e-3, 0, 5e-3);
}

/* ---- 4. index-1 DAE ---------------------------------------------------------------------------- */

static void test_index1(void) {
  printf("4. index-1 DAE x' = -x + z, 0 = z - sin t\n");
  tprob p = {.n = 2, .res = dae1_res, .jac = dae1_jac};
  static const unsigned char mask[2] = {1, 0};
  double x0[2] = {1, 0}, xd0[2] = {-1, 1}, t = 0;
  bdf *b = make(&p, mask, 1e-6, 1e-10, 0, 0);
  bdf_init(b, 0, x0, xd0, 0);
  double worst_x = 0, worst_z = 0;
  int rc = BDF_OK;
  while (t < 10 && (rc = bdf_step(b, 10, &t)) == BDF_OK) {
    const double *x = bdf_x(b);
    double ex = 1.5 * exp(-t) + 0.5 * (sin(t) - cos(t));
    worst_x = fmax(worst_x, fabs(x[0] - ex));
    worst_z = fmax(worst_z, fabs(x[1] - sin(t)));
  }
  report("index-1 DAE", b);
  printf("    max |x - exact| %.3g, max |z - sin t| %.3g\n", worst_x, worst_z);
  CHECK(rc == BDF_OK);
  CHECK(worst_x < 1e-5); /* |x| <= ~1: ten times rtol */
  /* z is exact once Newton has converged, and Newton stops within a third of a tolerance */
  CHECK(worst_z < 1e-6);
  bdf_free(b);
}

/* ---- 5. mass driven by a velocity source (index 2) ------------------------------------------- */

static void test_velocity_source(void) {
  printf("5. mass driven by a velocity source: m v' + F = 0, v = sin t\n");
  tprob p = {.n = 2, .res = vsrc_res, .jac = vsrc_jac, .m = 2.5};
  static const unsigned char mask[2] = {1, 0};
  /* F(0) is not known before the first step (it is the derivative of the source): start it at 0
   * and let the first completed step supply it. */
  double x0[2] = {0, 0}, xd0[2] = {1, 0}, t = 0;
  bdf *b = make(&p, mask, 1e-6, 1e-10, 0, 0);
  bdf_init(b, 0, x0, xd0, 0);
  double worst_f = 0, worst_v = 0;
  int rc = BDF_OK;
  while (t < 10 && (rc = bdf_step(b, 10, &t)) == BDF_OK) {
    const double *x = bdf_x(b);
    worst_v = fmax(worst_v, fabs(x[0] - sin(t)));
    if (bdf_get_stats(b)->steps > 3) worst_f = fmax(worst_f, fabs(x[1] + p.m * cos(t)) / p.m);
  }
  report("velocity source", b);
  printf("    max |F + m cos t| / m after 3 steps %.3g, max |v - sin t| %.3g\n", worst_f, worst_v);
  CHECK(rc == BDF_OK);
  CHECK(worst_f < 1e-3);
  CHECK(worst_v < 1e-6); /* to the Newton tolerance, as z above */
  bdf_free(b);
}

/* ---- 6. tstop landing and interpolation ------------------------------------------------------ */

static void test_tstop(void) {
  printf("6. landing on tstop, interpolation\n");
  tprob p = {.n = 1, .res = lin_res, .jac = lin_jac, .lambda = -1};
  double rtol = 1e-6, atol = 1e-10;
  static const double stops[] = {0.1, 0.25, 1.0 / 3.0, 0.7, 0.7000001, 1.0, 2.5, 2.9};
  double x0 = 1, xd0 = -1, t = 0, xprev = 1;
  bdf *b = make(&p, NULL, rtol, atol, 0, 0);
  bdf_init(b, 0, &x0, &xd0, 0);
  int passed_stop = 0, landed = 0;
  for (int s = 0; s < 8; s++) {
    while (t < stops[s]) {
      xprev = bdf_x(b)[0];
      if (bdf_step(b, stops[s], &t) != BDF_OK) break;
      passed_stop += t > stops[s];
    }
    landed += t == stops[s];
    CHECK(bdf_t(b) == t);
  }
  CHECK(passed_stop == 0);
  CHECK(landed == 8);
  report("tstop landing", b);
  /* asked to go where it already is: no step, no change */
  long steps = bdf_get_stats(b)->steps;
  double t2 = -1;
  CHECK(bdf_step(b, t, &t2) == BDF_OK);
  CHECK(t2 == t);
  CHECK(bdf_get_stats(b)->steps == steps);

  /* Interpolation inside the last step [tn - h, tn]. */
  double tn = bdf_t(b), h = bdf_get_stats(b)->h, worst = 0, worst_d = 0, xi, xdi;
  for (int i = 0; i <= 50; i++) {
    double ti = tn - h + h * i / 50.0;
    bdf_interp(b, ti, &xi, &xdi);
    worst = fmax(worst, fabs(xi - exp(-ti)) / (rtol * exp(-ti) + atol));
    worst_d = fmax(worst_d, fabs(xdi + exp(-ti)) / (rtol * exp(-ti) + atol));
  }
  printf("    last step h = %.3g, order %d: interpolation error %.3g tolerances (derivative %.3g)\n", h,
         bdf_get_stats(b)->order, worst, worst_d);
  CHECK(worst < 10);
  CHECK(worst_d < 100);
  bdf_interp(b, tn, &xi, &xdi);
  CHECK(xi == bdf_x(b)[0]);
  CHECK(xdi == bdf_xd(b)[0]);
  /* the polynomial also passes through the previous step's solution */
  bdf_interp(b, tn - h, &xi, NULL);
  CHECK_NEAR(xi, xprev, 1e-14, 1e-12);
  bdf_free(b);

  /* A landing step from 0.3 to 0.9: 0.3 + (0.9 - 0.3) is not 0.9 in floating point, yet the step
   * must end on 1.9 exactly. (x' = 0, so the big first step passes the error test.) */
  tprob q = {.n = 1, .res = lin_res, .jac = lin_jac, .lambda = 0};
  b = make(&q, NULL, rtol, atol, 0, 0);
  x0 = 1, xd0 = 0;
  bdf_init(b, 0.3, &x0, &xd0, 1.5);
  CHECK(0.3 + (0.9 - 0.3) != 0.9);
  CHECK(bdf_step(b, 0.9, &t) == BDF_OK);
  CHECK(t == 0.9);
  CHECK(bdf_t(b) == 0.9);
  CHECK(bdf_get_stats(b)->steps == 1);
  bdf_free(b);
}

/* ---- 7. restart after a jump --------------------------------------------------------------- */

static void test_restart(void) {
  printf("7. restart: x' = -x, x jumps to 2 x at t = 1\n");
  tprob p = {.n = 1, .res = lin_res, .jac = lin_jac, .lambda = -1};
  double rtol = 1e-6, atol = 1e-10, x0 = 1, xd0 = -1, t = 0;
  bdf *b = make(&p, NULL, rtol, atol, 0, 0);
  bdf_init(b, 0, &x0, &xd0, 0);
  while (t < 1 && bdf_step(b, 1, &t) == BDF_OK) {
  }
  CHECK(t == 1.0);
  CHECK_NEAR(bdf_x(b)[0], exp(-1.0), 0, 10 * rtol);
  double x1 = 2 * bdf_x(b)[0], xd1 = -x1;
  bdf_init(b, 1, &x1, &xd1, 0);
  CHECK(bdf_t(b) == 1.0);
  CHECK(bdf_x(b)[0] == x1);
  double xi;
  bdf_interp(b, 1, &xi, NULL);
  CHECK(xi == x1);
  CHECK(bdf_step(b, 2, &t) == BDF_OK);
  CHECK(bdf_get_stats(b)->order == 1); /* restarted at order 1 */
  double worst = 0;
  do {
    worst = fmax(worst, fabs(bdf_x(b)[0] - 2 * exp(-t)) / (2 * exp(-t)));
  } while (t < 2 && bdf_step(b, 2, &t) == BDF_OK);
  report("restart (both segments)", b);
  printf("    max relative error after the jump %.3g\n", worst);
  CHECK(t == 2.0);
  CHECK(worst < 10 * rtol);
  CHECK_NEAR(bdf_x(b)[0], 2 * exp(-2.0), 0, 10 * rtol);
  bdf_free(b);
}

/* ---- 8. failure ------------------------------------------------------------------------------ */

static void test_failure(void) {
  printf("8. residual fails for t > 0.5\n");
  tprob p = {.n = 1, .res = fail_res, .jac = lin_jac, .lambda = -1, .tfail = 0.5};
  double x0 = 1, xd0 = -1, t = 0;
  bdf *b = make(&p, NULL, 1e-6, 1e-10, 0, 0);
  bdf_init(b, 0, &x0, &xd0, 0);
  int rc = BDF_OK, calls = 0;
  while (t < 1 && calls < 100000 && (rc = bdf_step(b, 1, &t)) == BDF_OK) calls++;
  report("failing residual", b);
  printf("    status %d after %d steps at t = %.17g\n", rc, calls, t);
  CHECK(rc < 0);
  CHECK(rc == BDF_RES_FAIL || rc == BDF_TOO_SMALL);
  CHECK(calls < 1000);
  CHECK(t <= 0.5 && t > 0.4);
  CHECK(bdf_t(b) == t);
  /* the solution reached is still the right one */
  CHECK_NEAR(bdf_x(b)[0], exp(-t), 0, 1e-5);
  bdf_free(b);

  /* A matrix that is singular whatever the step ends the run with BDF_SETUP_FAIL. */
  tprob q = {.n = 1, .res = fail_res, .jac = zero_jac, .tfail = 1e300};
  b = make(&q, NULL, 1e-6, 1e-10, 0, 0);
  bdf_init(b, 0, &x0, &xd0, 0);
  t = 0;
  calls = 0;
  while (t < 1 && calls < 100000 && (rc = bdf_step(b, 1, &t)) == BDF_OK) calls++;
  report("singular matrix", b);
  printf("    status %d after %d steps\n", rc, calls);
  CHECK(rc == BDF_SETUP_FAIL);
  CHECK(calls == 0);
  CHECK(bdf_get_stats(b)->setups == 10);
  bdf_free(b);
  bdf_free(NULL);
}

int main(void) {
  test_linear();
  test_oscillator();
  test_robertson();
  test_index1();
  test_velocity_source();
  test_tstop();
  test_restart();
  test_failure();
  return test_summary("bdf");
}
